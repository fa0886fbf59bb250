"""Seeded clutter: settled without interpenetration, deterministic, in view (no ROS)."""

import numpy as np
import pytest

from panda_sim.clutter import build_clutter, generate_clutter
from panda_sim.scene import Scene
from panda_sim.world import Family, load_world


@pytest.fixture(scope="module")
def scene():
    s = Scene(load_world("pick_place"))
    yield s
    s.close()


def _poses(scene):
    return {g["name"]: g["pose"] for g in scene.ground_truth()}


@pytest.mark.parametrize("arrangement,n", [("packed", 6), ("pile", 6)])
def test_clutter_settles_without_interpenetration(scene, arrangement, n):
    w = build_clutter(scene, arrangement, n, seed=7)
    assert len(w.objects) >= n - 1  # a pile may shed one off the table
    assert scene.min_contact_distance() > -0.002  # m: contact slop only
    for g in scene.ground_truth():
        x, y, z = g["pose"][:3, 3]
        assert 0.30 < x < 0.62 and abs(y) < 0.19 and z > 0.2, g["name"]  # on the table, in view
    if arrangement == "packed":
        for g in scene.ground_truth():  # primitives still stand upright on the table
            if g["shape"] != "mesh":
                assert g["top_z"] - 0.2 == pytest.approx(g["dimensions"][2], abs=0.002), g["name"]


def test_clutter_is_deterministic_for_a_seed(scene):
    build_clutter(scene, "pile", 5, seed=3)
    a = _poses(scene)
    build_clutter(scene, "pile", 5, seed=3)
    b = _poses(scene)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-9)
    c = generate_clutter("pile", 5, seed=4)
    assert [o.name for o in c.objects] != list(a) or any(
        not np.allclose(o.position, a[o.name][:3, 3]) for o in c.objects)


def test_meshes_come_from_the_training_ids_only():
    w = generate_clutter("packed", 8, seed=11, families=[Family("mesh", "mesh")])
    ids = [int(o.mesh.split("/")[1]) for o in w.objects]
    assert all(i <= 799 for i in ids)
    with pytest.raises(ValueError, match="reserved"):
        generate_clutter("packed", 3, seed=0, families=[Family("ev", "mesh", mesh_ids=(800, 999))])
    generate_clutter("packed", 3, seed=0, families=[Family("ev", "mesh", mesh_ids=(800, 999))],
                     allow_eval_meshes=True)


def test_flat_families_lie_under_2_cm_and_leave_other_families_draws_unchanged():
    from scipy.spatial.transform import Rotation

    from panda_sim.world import WORLDS_DIR, load_families, object_vertices

    flat = load_families(WORLDS_DIR / "flat_families.yaml")
    for seed in range(12):
        (spec,) = generate_clutter("packed", 1, seed, families=flat).objects
        v = object_vertices(spec) @ Rotation.from_euler("xyz", spec.rpy).as_matrix().T
        assert v[:, 2].max() - v[:, 2].min() <= 0.02 + 1e-9, (spec.name, spec.size, spec.rpy)
        if spec.name.startswith("lying_cylinder"):
            assert abs(spec.rpy[0]) == pytest.approx(np.pi / 2) or abs(spec.rpy[1]) == pytest.approx(np.pi / 2)
    # upright families keep their draws: a pure yaw, as before lying existed
    for spec in generate_clutter("packed", 5, 3).objects:
        assert spec.rpy[0] == pytest.approx(0.0, abs=1e-9) and spec.rpy[1] == pytest.approx(0.0, abs=1e-9)
