"""The detector's network from its parameters: the checkpoint file, DetectorConfig, the load.

The node never runs on random weights unless `allow_random_weights` is true (tests): a
missing or unloadable checkpoint is a WeightsError whose message says what to do.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from graspnet_ros.detector_params import DEFAULT_CHECKPOINT, DetectorParams, shared_values
from ros_common.node_main import StartupError

REPO_ROOT = Path(__file__).resolve().parents[1]


class WeightsError(StartupError):
    """The detector cannot start: no usable weights (exit status 1)."""


def resolve_checkpoint(path: str) -> tuple[Path | None, list[Path]]:
    """The existing file `path` names (relative: cwd, then the repository root), and the
    places tried."""
    p = Path(os.path.expanduser(path))
    tried = [p] if p.is_absolute() else list(dict.fromkeys([Path.cwd() / p, REPO_ROOT / p]))
    for cand in tried:
        if cand.is_file():
            return cand.resolve(), tried
    return None, tried


# torch.save writes a zip archive (torch >= 1.6) or, before that, a pickle stream (protocol 2+
# starts with 0x80) or a tar archive (torch < 0.4). Anything else is no checkpoint at all.
_ZIP_MAGIC = b"PK\x03\x04"
_PICKLE_MAGIC = b"\x80"


def not_a_checkpoint_reason(path: Path) -> str | None:
    """Why the file at path cannot be a torch checkpoint, from its first bytes and layout
    (None: it may be one). torch.load's own errors on such a file say nothing useful
    (KeyError: 101, EOFError, IndexError: pop from empty list)."""
    import tarfile
    import zipfile

    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        return f"unreadable: {e.strerror or e}"
    if not head:
        return "empty file"
    if head.startswith(_ZIP_MAGIC):
        try:
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
        except (zipfile.BadZipFile, OSError) as e:
            return f"a damaged zip archive: {e}"
        if not any(n == "data.pkl" or n.endswith("/data.pkl") for n in names):
            return f"a zip archive without data.pkl ({len(names)} entries), not written by torch.save"
        return None
    if head.startswith(_PICKLE_MAGIC):
        return None
    try:
        if tarfile.is_tarfile(path):
            return None
    except OSError:
        pass
    if all(32 <= b < 127 or b in b"\t\n\r" for b in head):
        kind = "a text file"
    else:
        kind = "unknown binary data"
    return f"{kind}, starting {head!r}: neither a zip archive (torch.save) nor a pickle"


def check_checkpoint_file(path: Path) -> None:
    """Raises WeightsError "not a torch checkpoint: <path> (<reason>)" for a file that
    cannot hold weights at all."""
    why = not_a_checkpoint_reason(path)
    if why is not None:
        raise WeightsError(
            f"not a torch checkpoint: {path} ({why}). To fix: pass `-p checkpoint_path:=` a "
            f"graspnet-baseline checkpoint (as checkpoint-rs.tar) or the shipped "
            f"{REPO_ROOT / DEFAULT_CHECKPOINT}.")


def detector_config(params: DetectorParams, checkpoint: Path | None):
    """DetectorConfig from the parameters: every field the two share by name, plus the
    resolved checkpoint and the torch thread count (0 = torch's default)."""
    from graspnet_ros.grasp_detector import DetectorConfig

    return DetectorConfig(**{
        **shared_values(DetectorConfig, params),
        "num_threads": params.torch_threads or None,
        "checkpoint_path": str(checkpoint) if checkpoint is not None else None,
        "allow_random_weights": checkpoint is None and params.allow_random_weights})


def _not_found(params: DetectorParams, where: str) -> WeightsError:
    return WeightsError(
        f"GraspNet checkpoint not found: checkpoint_path '{params.checkpoint_path}' "
        f"(tried {where}). Refusing to run on random weights. To fix: put the weights at "
        f"{REPO_ROOT / DEFAULT_CHECKPOINT} (the weights this repository ships), or pass "
        f"`--ros-args -p checkpoint_path:=/abs/path/checkpoint-rs.tar` (graspnet-baseline's "
        f"official RealSense weights, a .tar holding model_state_dict), or, for tests "
        f"only, `-p allow_random_weights:=true`.")


def build_detector(params: DetectorParams, log_info: Callable[[str], None],
                   log_warn: Callable[[str], None]):
    """GraspDetector from the parameters; raises WeightsError with the load report."""
    from graspnet_ros.grasp_detector import GraspDetector

    found, tried = resolve_checkpoint(params.checkpoint_path)
    where = ", ".join(str(t) for t in tried)
    if found is None and not params.allow_random_weights:
        raise _not_found(params, where)
    if found is not None:
        check_checkpoint_file(found)
    try:
        detector = GraspDetector(detector_config(params, found))
    except Exception as e:  # a mismatched or unreadable file: the report is in the message
        raise WeightsError(
            f"GraspNet checkpoint {found} could not be loaded: {type(e).__name__}: {e}\n"
            f"To fix: pass `-p checkpoint_path:=` a graspnet-baseline checkpoint (162 "
            f"tensors, 1,025,964 parameters, as checkpoint-rs.tar).") from e
    if found is None:
        log_warn(f"RANDOM WEIGHTS: no checkpoint at '{params.checkpoint_path}' (tried {where}); "
                 f"allow_random_weights is true, so GraspNet runs with random initial weights. "
                 f"Its grasps are meaningless: use this for tests only.")
    else:
        report = detector.load_report
        log_info(f"weights loaded: {report if report is not None else found}")
    log_info(f"detector on {detector.device}: num_point {params.num_point}, voxel "
             f"{params.voxel_size} m, top_k {params.top_k}, collision filter "
             f"{params.collision_model if params.run_collision else 'off'}")
    return detector
