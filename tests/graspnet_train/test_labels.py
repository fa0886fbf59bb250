"""Grasp labels on analytic cases: boxes and cylinders of known size on a table."""

import numpy as np
import pytest

from graspnet_ros.gripper import PANDA_GRIPPER
from graspnet_train.labels import (
    MU_LEVELS,
    GraspLabeler,
    SceneGeometry,
    grasp_views,
    score_from_level,
    template_rotations,
    viewpoint_to_matrix,
)
from graspnet_train.scenes import sample_box_surface, sample_cylinder_surface

TZ = 0.20


@pytest.fixture(scope="module")
def labeler():
    return GraspLabeler()


def box_scene(objects, spacing=0.004):
    """objects: list of (size xyz, centre xy) boxes standing on the table."""
    P, N, O = [], [], []
    for i, (size, (x, y)) in enumerate(objects):
        p, n = sample_box_surface(size, spacing)
        P.append(p + [x, y, TZ + size[2] / 2])
        N.append(n)
        O.append(np.full(len(p), i))
    return SceneGeometry(np.concatenate(P), np.concatenate(N), np.concatenate(O), TZ)


def label_one(labeler, geom, point, normal, obj=0):
    lab = labeler.label(geom, np.array([point]), np.array([obj]), np.array([normal]))
    return lab


def test_templates_follow_the_conventions():
    v = grasp_views()
    assert v.shape == (300, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1, atol=1e-12)
    R = template_rotations()
    assert R.shape == (300, 12, 3, 3)
    np.testing.assert_allclose(R[:, :, :, 0], -np.repeat(v[:, None], 12, 1), atol=1e-12)  # approach = -view
    np.testing.assert_allclose(np.linalg.det(R), 1, atol=1e-9)
    np.testing.assert_allclose(np.einsum("vaji,vajk->vaik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    # angle 0 closing axis is normalise([-a_y, a_x, 0]); angle k*pi/12 turns it about approach
    a = np.array([[0.3, -0.2, -0.9]])
    R0 = viewpoint_to_matrix(a, np.array([0.0]))[0]
    y = np.array([0.2, 0.3, 0.0]) / np.linalg.norm([0.2, 0.3])
    np.testing.assert_allclose(R0[:, 1], y, atol=1e-12)
    R1 = viewpoint_to_matrix(a, np.array([np.pi / 2]))[0]
    np.testing.assert_allclose(R1[:, 1], R0[:, 2], atol=1e-12)


def test_score_levels_decrease_with_mu():
    s = score_from_level(np.arange(len(MU_LEVELS) + 1))
    assert s[0] == 0 and np.all(np.diff(s[1:]) < 0)
    np.testing.assert_allclose(s[1], np.log(MU_LEVELS[-1] / MU_LEVELS[0]), rtol=1e-6)


def test_box_narrow_side_grasp_has_its_width_and_wide_side_is_rejected(labeler):
    size = (0.04, 0.10, 0.05)          # 4 cm across x, 10 cm (> 8 cm opening) across y
    geom = box_scene([(size, (0.5, 0.0))])
    top = np.array([0.5, 0.0, TZ + size[2]])
    lab = label_one(labeler, geom, top, [0, 0, 1])
    R = labeler.R
    level = lab.level[0]
    down = R[:, 0, :, 0][:, 2] < -0.95                          # approach nearly straight down
    closing = R[:, :, :, 1]
    across_x = np.abs(closing[..., 0]) > 0.97                   # (V, A)
    across_y = np.abs(closing[..., 1]) > 0.94
    good = (level > 0) & (down[:, None] & across_x)[..., None]
    assert good.any(), "no top-down grasp across the 4 cm side"
    # tilted approaches cut the box obliquely (wider slab); the straightest one is exact
    v = np.argmin(R[:, 0, 2, 0])
    a = np.argmax(np.abs(closing[v, :, 0]))
    assert (level[v, a] > 0).all()
    np.testing.assert_allclose(lab.width[0, v, a], 0.04, atol=0.002)
    assert level[v, a].max() == 1                              # flat faces: lowest mu level
    assert lab.width[0][good].min() >= 0.04 - 0.002
    # nothing across the 10 cm side survives (the open fingers land on the box)
    assert not (level > 0)[across_y].any()
    assert lab.collision[0][across_y & down[:, None]].all()


def test_box_wider_than_opening_in_both_directions_has_no_grasp_from_above(labeler):
    size = (0.09, 0.09, 0.05)
    geom = box_scene([(size, (0.5, 0.0))])
    lab = label_one(labeler, geom, np.array([0.5, 0.0, TZ + size[2]]), [0, 0, 1])
    assert not (lab.level > 0).any()


def test_grasps_reaching_below_the_table_are_rejected(labeler):
    size = (0.04, 0.04, 0.03)          # a low box: side grasps near the table
    geom = box_scene([(size, (0.5, 0.0))])
    p = np.array([0.5 + size[0] / 2, 0.0, TZ + 0.006])          # side face, 6 mm above the table
    lab = label_one(labeler, geom, p, [1, 0, 0])
    R = labeler.R
    for j, d in enumerate(labeler.cfg.depths):
        corners = PANDA_GRIPPER.box_corners(d)                   # (K, 3) grasp frame
        low = p[2] + np.einsum("vaj,kj->vak", R[:, :, 2, :], corners).min(axis=2)
        below = low < TZ
        assert below.any()
        assert not (lab.level[0, :, :, j] > 0)[below].any()
        assert lab.collision[0, :, :, j][below].all()
    # a tall box has side grasps (horizontal approach, thickness axis vertical) high enough
    tall = (0.04, 0.04, 0.10)
    geom2 = box_scene([(tall, (0.5, 0.0))])
    p2 = np.array([0.5 + tall[0] / 2, 0.0, TZ + 0.07])
    lab2 = label_one(labeler, geom2, p2, [1, 0, 0])
    horizontal = np.abs(R[:, 0, 2, 0]) < 0.15
    ok = (lab2.level[0] > 0) & horizontal[:, None, None]
    assert ok.any()
    np.testing.assert_allclose(lab2.width[0][ok].min(), 0.04, atol=0.003)


def test_standing_cylinder_is_grasped_from_above_at_every_angle(labeler):
    d, h = 0.05, 0.08
    p, n = sample_cylinder_surface(d, h, 0.004)
    geom = SceneGeometry(p + [0.5, 0.0, TZ + h / 2], n, np.zeros(len(p), int), TZ)
    lab = label_one(labeler, geom, np.array([0.5, 0.0, TZ + h]), [0, 0, 1])
    top_view = np.argmin(labeler.R[:, 0, 2, 0])                # the most downward approach
    level = lab.level[0, top_view]                               # (A, D)
    assert (level > 0).any(axis=1).all(), level
    w = lab.width[0, top_view][level > 0]
    np.testing.assert_allclose(w, d, atol=0.004)


def test_other_object_between_the_fingers_blocks_the_grasp(labeler):
    # a 3 cm box with a thin 1 cm plate 1 cm beside it: closing across both is blocked
    objs = [((0.03, 0.03, 0.05), (0.5, 0.0)), ((0.01, 0.03, 0.05), (0.5 + 0.015 + 0.01 + 0.005, 0.0))]
    geom = box_scene(objs)
    lab = label_one(labeler, geom, np.array([0.5, 0.0, TZ + 0.05]), [0, 0, 1])
    R = labeler.R
    down = R[:, 0, :, 0][:, 2] < -0.95
    across_x = np.abs(R[:, :, :, 1][..., 0]) > 0.97
    across_y = np.abs(R[:, :, :, 1][..., 1]) > 0.97
    sel_x = (down[:, None] & across_x)
    sel_y = (down[:, None] & across_y)
    assert not (lab.level[0][sel_x] > 0).any()       # the plate sits inside the closing space
    assert (lab.level[0][sel_y] > 0).any()           # across y the plate is outside the fingers


def test_tolerance_is_positive_inside_a_face_and_zero_where_invalid(labeler):
    size = (0.04, 0.06, 0.05)
    geom = box_scene([(size, (0.5, 0.0))])
    xs, ys = np.meshgrid(np.linspace(-0.015, 0.015, 4), np.linspace(-0.02, 0.02, 5), indexing="ij")
    pts = np.c_[0.5 + xs.ravel(), ys.ravel(), np.full(xs.size, TZ + size[2])]
    lab = labeler.label(geom, pts, np.zeros(len(pts), int), np.tile([0, 0, 1.0], (len(pts), 1)))
    assert lab.tolerance.shape == lab.level.shape
    assert (lab.tolerance[lab.level == 0] == 0).all()
    assert lab.tolerance.max() >= 0.01
    assert lab.tolerance.max() <= 0.05 + 1e-9


def test_no_grasp_points_give_empty_labels(labeler):
    geom = box_scene([((0.04, 0.04, 0.05), (0.5, 0.0))])
    lab = labeler.label(geom, np.zeros((0, 3)), np.zeros(0, int), np.zeros((0, 3)))
    assert lab.points.shape == (0, 3) and len(lab.level) == 0 and len(lab.tolerance) == 0
