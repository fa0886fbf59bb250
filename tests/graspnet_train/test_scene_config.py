"""Scene configs: family weights, validation, and resuming a dataset with the same config only."""

import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from graspnet_train.scenes import (
    SceneConfig,
    check_same_config,
    scene_families,
    scene_path,
    weighted_families,
)

REPO = Path(__file__).resolve().parents[2]


def test_family_weights_multiply_the_draw_weights():
    fams = {f.name: f.weight for f in scene_families(SceneConfig(family_weights={"mesh": 3.0}))}
    assert fams == {"box": 1.0, "cylinder": 1.0, "mesh": 3.0}


def test_mesh_weight_draws_more_meshes():
    from panda_sim.clutter import generate_clutter

    def shapes(cfg):
        fams = scene_families(cfg)
        return Counter(o.shape for s in range(150) for o in generate_clutter("pile", 2, s, families=fams).objects)

    plain, favoured = shapes(SceneConfig()), shapes(SceneConfig(family_weights={"mesh": 3.0}))
    assert plain["mesh"] / sum(plain.values()) < 0.45
    assert favoured["mesh"] / sum(favoured.values()) > 0.5


def test_family_lists_add_the_flat_families_to_the_draw():
    cfg = SceneConfig(family_lists=("families", "flat_families"), family_weights={"plate": 2.0})
    fams = {f.name: f.weight for f in scene_families(cfg)}
    assert fams == {"box": 1.0, "cylinder": 1.0, "mesh": 1.0, "plate": 2.0, "lying_cylinder": 1.0}
    with pytest.raises(ValueError, match="twice"):
        scene_families(SceneConfig(family_lists=("families", "families")))


def test_a_file_from_before_a_config_field_existed_was_made_with_its_default(small_scene_dir,
                                                                             small_cfg, tmp_path):
    import json

    import numpy as np

    root, _ = small_scene_dir
    with np.load(scene_path(root, 3)) as z:
        arrays = dict(z)
    meta = json.loads(str(arrays["meta"]))
    del meta["config"]["family_lists"]
    arrays["meta"] = np.array(json.dumps(meta))
    old = tmp_path / "scene_000003.npz"
    np.savez_compressed(old, **arrays)
    check_same_config(old, SceneConfig(**small_cfg))
    with pytest.raises(ValueError, match="family_lists"):
        check_same_config(old, SceneConfig(**dict(small_cfg, family_lists=("flat_families",))))


def test_bad_family_weights_are_refused():
    with pytest.raises(ValueError, match="unknown families"):
        scene_families(SceneConfig(family_weights={"meshes": 3.0}))
    with pytest.raises(ValueError, match="nothing to draw"):
        weighted_families(scene_families(SceneConfig()), {"box": 0, "cylinder": 0, "mesh": 0})
    with pytest.raises(ValueError, match=">= 0"):
        SceneConfig(family_weights={"mesh": -1.0})
    with pytest.raises(ValueError, match="min_objects"):
        SceneConfig(min_objects=3, max_objects=2)


def test_scene_files_remember_their_config(small_scene_dir, small_cfg):
    root, _ = small_scene_dir
    check_same_config(scene_path(root, 3), SceneConfig(**small_cfg))
    with pytest.raises(ValueError, match="max_objects: file 2 vs asked 8"):
        check_same_config(scene_path(root, 3), SceneConfig(**dict(small_cfg, max_objects=8)))


def _make_dataset(*args):
    return subprocess.run([sys.executable, "scripts/make_dataset.py", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_make_dataset_resumes_only_with_the_same_config(small_scene_dir, tmp_path):
    root, _ = small_scene_dir
    shutil.copy(scene_path(root, 3), scene_path(tmp_path, 3))
    same = ["--out", str(tmp_path), "--scenes", "1", "--start-seed", "3", "--views", "2",
            "--min-objects", "2", "--max-objects", "2", "--grasp-spacing", "0.02"]
    out = _make_dataset(*same)
    assert out.returncode == 0, out.stderr
    assert "1 already done, 0 to generate" in out.stdout
    out = _make_dataset(*same[:-2])                  # default grasp spacing: another config
    assert out.returncode != 0
    assert "grasp_spacing: file 0.02 vs asked 0.012" in out.stderr
    out = _make_dataset(*same, "--family-weight", "mesh")
    assert out.returncode != 0 and "expects NAME=WEIGHT" in out.stderr


def test_a_seed_with_no_grasp_point_is_skipped_and_reported(tmp_path):
    # seed 110018 of these sparse val scenes is a lone 1 mm thin plate: nothing above the table
    out = _make_dataset("--out", str(tmp_path), "--split", "val", "--scenes", "1", "--start-seed", "110018",
                        "--views", "2", "--min-objects", "1", "--max-objects", "2", "--family-weight", "mesh=3")
    assert out.returncode == 0, out.stderr
    assert "skipped 1 seed(s)" in out.stdout and "scene 110018: no grasp point visible" in out.stdout
    assert not list(tmp_path.glob("scene_*.npz"))
