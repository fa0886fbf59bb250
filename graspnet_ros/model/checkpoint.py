"""Checkpoint load/save for GraspNet with a load report that refuses silent mismatches."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
import torch.nn as nn

_PREFIX = "module."


class CheckpointMismatchError(RuntimeError):
    """The checkpoint's tensors do not match the model (names or shapes)."""


@dataclass
class LoadReport:
    """What a load did: counts, stripped prefix, and every mismatch by name."""

    source: str
    num_tensors: int = 0
    num_parameters: int = 0
    stripped_prefix: bool = False
    missing: list[str] = field(default_factory=list)
    unexpected: list[str] = field(default_factory=list)
    mismatched: list[tuple[str, tuple[int, ...], tuple[int, ...]]] = field(default_factory=list)
    epoch: Any = None
    partial: bool = False

    @property
    def ok(self) -> bool:
        return not (self.missing or self.unexpected or self.mismatched)

    def __str__(self) -> str:
        lines = [
            f"checkpoint {self.source}: {self.num_tensors} tensors, {self.num_parameters:,} parameters"
            + (f", epoch {self.epoch}" if self.epoch is not None else "")
            + (", stripped 'module.' prefix" if self.stripped_prefix else ""),
        ]
        if self.ok:
            lines.append("  all names and shapes match the model")
        for name in self.missing:
            lines.append(f"  missing in checkpoint: {name}")
        for name in self.unexpected:
            lines.append(f"  unexpected in checkpoint: {name}")
        for name, want, got in self.mismatched:
            lines.append(f"  shape mismatch: {name}: model {list(want)}, checkpoint {list(got)}")
        if self.partial and not self.ok:
            lines.append("  PARTIAL LOAD: only matching tensors were copied")
        return "\n".join(lines)


def extract_state_dict(obj: Any) -> tuple[dict[str, torch.Tensor], Any]:
    """The state_dict inside a checkpoint object ({'model_state_dict': ...} or bare) and its epoch."""
    if isinstance(obj, Mapping) and "model_state_dict" in obj:
        return dict(obj["model_state_dict"]), obj.get("epoch")
    if isinstance(obj, Mapping) and all(isinstance(v, torch.Tensor) for v in obj.values()):
        return dict(obj), None
    raise CheckpointMismatchError("checkpoint holds neither {'model_state_dict': ...} nor a bare state_dict")


def load_checkpoint(model: nn.Module, source: str | os.PathLike | Mapping, allow_partial: bool = False,
                    map_location: str | torch.device = "cpu") -> LoadReport:
    """Load weights into ``model`` and return a report.

    Args:
        model: the network.
        source: a file path (torch.save format, e.g. the official ``checkpoint-rs.tar``), or
            an already loaded checkpoint object / state_dict.
        allow_partial: copy only the matching tensors instead of refusing on a mismatch.
        map_location: device for ``torch.load``.
    Raises:
        CheckpointMismatchError: on any missing, unexpected or mis-shaped tensor (their
            names are in the message) unless ``allow_partial``; the model is then unchanged.
        FileNotFoundError: the path does not exist.
    """
    if isinstance(source, Mapping):
        obj, label = source, "<in-memory>"
    else:
        label = os.fspath(source)
        if not os.path.isfile(label):
            raise FileNotFoundError(f"checkpoint not found: {label}")
        # weights_only: a checkpoint is data; never execute pickled code from it
        obj = torch.load(label, map_location=map_location, weights_only=True)
    state, epoch = extract_state_dict(obj)
    report = LoadReport(source=label, epoch=epoch, partial=allow_partial)
    if state and all(k.startswith(_PREFIX) for k in state):
        state = {k[len(_PREFIX):]: v for k, v in state.items()}
        report.stripped_prefix = True
    report.num_tensors = len(state)
    # learnable parameters only (BatchNorm running statistics are buffers)
    buffers = ("running_mean", "running_var", "num_batches_tracked")
    report.num_parameters = sum(int(v.numel()) for k, v in state.items() if not k.endswith(buffers))

    own = model.state_dict()
    report.missing = [k for k in own if k not in state]
    report.unexpected = [k for k in state if k not in own]
    report.mismatched = [(k, tuple(own[k].shape), tuple(state[k].shape)) for k in own
                         if k in state and tuple(own[k].shape) != tuple(state[k].shape)]
    if not report.ok and not allow_partial:
        raise CheckpointMismatchError("refusing to load a mismatched checkpoint (pass allow_partial=True to "
                                      "copy only matching tensors)\n" + str(report))
    bad = {name for name, _, _ in report.mismatched}
    usable = {k: v for k, v in state.items() if k in own and k not in bad}
    model.load_state_dict(usable, strict=False)
    return report


def save_checkpoint(model: nn.Module, path: str | os.PathLike, **extra: Any) -> None:
    """Write ``{'model_state_dict': ..., **extra}`` in the official checkpoint layout."""
    payload = {"model_state_dict": model.state_dict(), **extra}
    torch.save(payload, os.fspath(path))
