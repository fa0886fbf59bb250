"""World files and object families (no ROS)."""

import pytest

from panda_sim.world import (
    EVAL_MESH_IDS,
    Family,
    ObjectSpec,
    load_families,
    load_world,
    mesh_scale,
    object_vertices,
    spec_dimensions,
)


def test_pick_place_is_the_seed_scene():
    w = load_world("pick_place")
    assert w.table.top_z == pytest.approx(0.20)
    objs = {o.name: o for o in w.objects}
    assert set(objs) == {"red_cube", "green_cylinder", "blue_cube"}
    red, green, blue = objs["red_cube"], objs["green_cylinder"], objs["blue_cube"]
    assert red.shape == "box" and red.size == (0.04, 0.04, 0.04)
    assert red.position == pytest.approx((0.36, -0.10, 0.22))
    assert green.shape == "cylinder" and green.size == (0.06, 0.06, 0.08)
    assert green.position == pytest.approx((0.42, 0.09, 0.24))
    assert blue.size == (0.05, 0.05, 0.05) and blue.position == pytest.approx((0.46, -0.03, 0.225))
    assert blue.rpy[2] != 0 and blue.rpy[:2] == (0, 0)
    for o in w.objects:
        assert o.mass_kg > 0 and o.lateral_friction > 0 and len(o.rgba) == 4


def test_mesh_objects_scale_to_size_and_sit_on_the_table():
    w = load_world("mesh_demo")
    for o in w.objects:
        dims = spec_dimensions(o)
        assert max(dims) == pytest.approx(max(o.size), rel=1e-6)
        assert o.position[2] + object_vertices(o)[:, 2].min() == pytest.approx(w.table.top_z)
        assert mesh_scale(o) > 0


def test_bad_objects_are_refused():
    with pytest.raises(ValueError, match="shape"):
        ObjectSpec("x", "sphere", (0.1, 0.1, 0.1), (0, 0, 0))
    with pytest.raises(ValueError, match="mesh"):
        ObjectSpec("x", "mesh", (0.1, 0.1, 0.1), (0, 0, 0))
    with pytest.raises(FileNotFoundError):
        load_world("no_such_world")


def test_families_keep_evaluation_meshes_out():
    fams = {f.name: f for f in load_families()}
    assert fams["mesh"].mesh_ids == (0, 799)
    assert Family("m", "mesh").mesh_ids[1] < EVAL_MESH_IDS[0]  # the default too
    for f in fams.values():
        assert f.size_xy[1] <= 0.07 and f.size_max[1] <= 0.08  # a 0.08 m gripper can take them
