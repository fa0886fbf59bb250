"""graspnet_ros.weights: a file that is no torch checkpoint is named as such, before torch.load."""

import random
import zipfile

import pytest

from graspnet_ros.detector_params import DetectorParams
from graspnet_ros.weights import REPO_ROOT, WeightsError, build_detector, not_a_checkpoint_reason

SHIPPED = REPO_ROOT / "models" / "graspnet_panda.tar"


def _build(path):
    return build_detector(DetectorParams(checkpoint_path=str(path)), lambda _: None, lambda _: None)


@pytest.mark.parametrize("content, reason", [
    (b"these are not weights\n", "a text file, starting b'these ar'"),
    (b"\x01" + random.Random(0).randbytes(4095), "unknown binary data"),
    (b"", "empty file"),
])
def test_a_file_that_is_no_checkpoint_is_named_with_the_reason(tmp_path, content, reason):
    bad = tmp_path / "bad.tar"
    bad.write_bytes(content)
    with pytest.raises(WeightsError) as e:
        _build(bad)
    text = str(e.value)
    assert text.startswith(f"not a torch checkpoint: {bad} ("), text
    assert reason in text, text
    assert e.value.exit_code == 1


def test_a_zip_without_torch_data_is_not_a_checkpoint(tmp_path):
    bad = tmp_path / "other.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("readme.txt", "hi")
    assert "a zip archive without data.pkl" in not_a_checkpoint_reason(bad)


def test_real_checkpoints_pass_the_check(tmp_path):
    import torch

    assert not_a_checkpoint_reason(SHIPPED) is None
    legacy = tmp_path / "legacy.tar"
    torch.save({"model_state_dict": {}}, legacy, _use_new_zipfile_serialization=False)
    assert not_a_checkpoint_reason(legacy) is None
