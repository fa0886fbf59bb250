"""Scene generation: determinism for a seed, the held-out mesh exclusion, camera views."""

import numpy as np
import pytest

from graspnet_train.dataset import GraspViewDataset, check_scene_allowed, scene_files
from graspnet_train.scenes import (
    EVAL_MESH_FIRST,
    HeldOutObjectError,
    SceneConfig,
    check_training_world,
    generate_scene,
    mesh_id_of,
    save_scene,
    scene_path,
)


def test_same_seed_same_scene(small_scene_dir, small_cfg):
    _, first = small_scene_dir
    again = generate_scene(3, SceneConfig(**small_cfg))
    assert [o["name"] for o in again.objects] == [o["name"] for o in first.objects]
    for a, b in zip(again.objects, first.objects):
        np.testing.assert_allclose(a["pose"], b["pose"], atol=1e-9)
    assert len(again.views) == len(first.views)
    for a, b in zip(again.views, first.views):
        np.testing.assert_array_equal(a["q"], b["q"])
        np.testing.assert_array_equal(a["cloud"], b["cloud"])
        np.testing.assert_array_equal(a["obj"], b["obj"])
    np.testing.assert_array_equal(again.labels.points, first.labels.points)
    np.testing.assert_array_equal(again.labels.level, first.labels.level)
    np.testing.assert_array_equal(again.labels.tolerance, first.labels.tolerance)


def test_views_see_objects_from_above(small_scene_dir):
    _, data = small_scene_dir
    for v in data.views:
        assert v["T_wc"][2, 2] < -0.5                      # optical axis points down
        assert len(v["cloud"]) > 1000
        assert (v["obj"] >= 0).any() and (v["obj"] < 0).any()   # objects and table
        w = v["cloud"] @ v["T_wc"][:3, :3].T + v["T_wc"][:3, 3]
        assert w[:, 2].min() > 0.19 - 1e-6                  # cropped as the detector does
    np.testing.assert_allclose(data.views[0]["q"], [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    assert len(data.labels.points) > 0 and (data.labels.level > 0).any()


def test_mesh_ids_of_paths():
    assert mesh_id_of("random_urdfs/042/042.urdf") == 42
    assert mesh_id_of("/x/pybullet_data/random_urdfs/850/850.urdf") == 850
    assert mesh_id_of(None) is None and mesh_id_of("worlds/thing.obj") is None


def test_held_out_meshes_are_refused_for_training():
    from panda_sim.world import ObjectSpec, World

    ok = World("w", objects=[ObjectSpec("m", "mesh", (0.05,) * 3, (0.4, 0, 0.25), mesh="random_urdfs/799/799.urdf")])
    check_training_world(ok)
    bad = World("w", objects=[ObjectSpec("m", "mesh", (0.05,) * 3, (0.4, 0, 0.25), mesh="random_urdfs/800/800.urdf")])
    with pytest.raises(HeldOutObjectError):
        check_training_world(bad)
    with pytest.raises(HeldOutObjectError):
        check_scene_allowed({"split": "unseen", "objects": []}, allow_unseen=False)
    with pytest.raises(HeldOutObjectError):
        check_scene_allowed({"split": "train", "objects": [{"mesh_id": 912}]}, allow_unseen=False)
    check_scene_allowed({"split": "unseen", "objects": [{"mesh_id": 912}]}, allow_unseen=True)


def test_training_draws_never_use_ids_800_to_999():
    from panda_sim.clutter import generate_clutter
    from panda_sim.world import load_families

    fams = load_families()
    ids = []
    for seed in range(200):
        w = generate_clutter("pile", 8, seed, families=fams)
        check_training_world(w)
        ids += [mesh_id_of(o.mesh) for o in w.objects if o.mesh]
    assert ids and max(ids) < EVAL_MESH_FIRST


def test_training_loader_refuses_an_unseen_scene_file(small_scene_dir, tmp_path):
    root, data = small_scene_dir
    import dataclasses

    fake = dataclasses.replace(data, split="unseen", seed=200_000)
    save_scene(fake, scene_path(tmp_path, 200_000))
    with pytest.raises(HeldOutObjectError):
        scene_files(tmp_path)
    with pytest.raises(HeldOutObjectError):
        GraspViewDataset([scene_path(tmp_path, 200_000)])
    assert len(GraspViewDataset([scene_path(tmp_path, 200_000)], allow_unseen=True)) == len(data.views)
