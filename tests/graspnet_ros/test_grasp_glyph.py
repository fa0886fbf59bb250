"""The drawn gripper: graspnetAPI's plot_gripper_pro_max boxes, closing along R column 1."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.grasp_glyph import (
    BOX_EDGES,
    BOX_FACES,
    BOX_TRIANGLES,
    DEPTH_BASE,
    FINGER_WIDTH,
    GRIPPER_HEIGHT,
    PART_NAMES,
    TAIL_LENGTH,
    gripper_boxes,
    gripper_boxes_local,
    gripper_mesh,
)


def random_rotation(rng) -> np.ndarray:
    return Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()


def test_boxes_match_plot_gripper_pro_max():
    boxes = dict(zip(PART_NAMES, gripper_boxes_local(width=0.06, depth=0.03)))
    lo = {k: v.min(axis=0) for k, v in boxes.items()}
    hi = {k: v.max(axis=0) for k, v in boxes.items()}
    # Fingers: from 0.024 behind the contact point to depth ahead; outside ±width/2.
    np.testing.assert_allclose(lo["left"], [-0.024, -0.034, -0.002])
    np.testing.assert_allclose(hi["left"], [0.03, -0.03, 0.002])
    np.testing.assert_allclose(lo["right"], [-0.024, 0.03, -0.002])
    np.testing.assert_allclose(hi["right"], [0.03, 0.034, 0.002])
    np.testing.assert_allclose(lo["base"], [-0.024, -0.03, -0.002])
    np.testing.assert_allclose(hi["base"], [-0.02, 0.03, 0.002])
    np.testing.assert_allclose(lo["tail"], [-0.064, -0.002, -0.002])
    np.testing.assert_allclose(hi["tail"], [-0.024, 0.002, 0.002])


def test_fingers_close_along_column_1():
    """The finger centroids' line is R column 1 (dot ±1), orthogonal to column 2."""
    R = Rotation.from_euler("zyx", [0.7, -0.4, 1.2]).as_matrix()
    t = np.array([0.4, 0.1, 0.25])
    verts, parts = gripper_mesh(t, R, width=0.05, depth=0.02)
    assert verts.shape == (144, 3)
    parts = np.array(parts)
    d = verts[parts == "right"].mean(axis=0) - verts[parts == "left"].mean(axis=0)
    d /= np.linalg.norm(d)
    assert abs(d @ R[:, 1]) == pytest.approx(1.0, abs=1e-9)
    assert abs(d @ R[:, 2]) == pytest.approx(0.0, abs=1e-9)


def test_gripper_boxes_fingers_at_half_width_tips_at_depth():
    rng = np.random.default_rng(3)
    R, t, width, depth = random_rotation(rng), rng.normal(size=3), 0.047, 0.03
    boxes = gripper_boxes(R, t, width, depth)
    assert len(boxes) == 4 and all(b.shape == (8, 3) for b in boxes)
    left, right, bottom, tail = [(b - t) @ R for b in boxes]  # coordinates along R's columns
    e = 1e-12
    # fingers: inner faces exactly at -+width/2 along column 1, finger_width thick outward
    assert np.allclose(sorted(set(np.round(left[:, 1], 12))), [-width / 2 - FINGER_WIDTH, -width / 2], atol=e)
    assert np.allclose(sorted(set(np.round(right[:, 1], 12))), [width / 2, width / 2 + FINGER_WIDTH], atol=e)
    # tips at depth along column 0 (approach); backs at -(depth_base + finger_width)
    for f in (left, right):
        assert np.isclose(f[:, 0].max(), depth, atol=e)
        assert np.isclose(f[:, 0].min(), -(DEPTH_BASE + FINGER_WIDTH), atol=e)
        assert np.allclose(np.abs(f[:, 2]), GRIPPER_HEIGHT / 2, atol=e)
    # the base bridges the opening; the tail sticks out behind it on the centre line
    assert np.isclose(bottom[:, 1].min(), -width / 2, atol=e) and np.isclose(bottom[:, 1].max(), width / 2, atol=e)
    assert np.allclose([bottom[:, 0].min(), bottom[:, 0].max()], [-(DEPTH_BASE + FINGER_WIDTH), -DEPTH_BASE], atol=e)
    assert np.allclose([tail[:, 0].min(), tail[:, 0].max()],
                       [-(TAIL_LENGTH + DEPTH_BASE + FINGER_WIDTH), -(DEPTH_BASE + FINGER_WIDTH)], atol=e)
    assert np.allclose([tail[:, 1].min(), tail[:, 1].max()], [-FINGER_WIDTH / 2, FINGER_WIDTH / 2], atol=e)
    # the finger centroids' line is column 1, not column 2: a swap rolls the hand 90 deg
    d = boxes[1].mean(axis=0) - boxes[0].mean(axis=0)
    d /= np.linalg.norm(d)
    assert np.isclose(d @ R[:, 1], 1.0) and abs(d @ R[:, 2]) < 1e-12 and abs(d @ R[:, 0]) < 1e-12


def test_box_index_tables_are_a_closed_box():
    assert BOX_EDGES.shape == (12, 2) and BOX_FACES.shape == (6, 4) and BOX_TRIANGLES.shape == (12, 3)
    box = gripper_boxes(np.eye(3), np.zeros(3), 0.04, 0.02)[0]
    lengths = np.linalg.norm(box[BOX_EDGES[:, 0]] - box[BOX_EDGES[:, 1]], axis=1)
    want = {FINGER_WIDTH, GRIPPER_HEIGHT, 0.02 + DEPTH_BASE + FINGER_WIDTH}
    assert np.allclose(sorted(set(np.round(lengths, 12))), sorted(want))
    # triangles face outwards: each normal points away from the box centre
    c = box.mean(axis=0)
    for tri in BOX_TRIANGLES:
        p = box[tri]
        assert np.cross(p[1] - p[0], p[2] - p[0]) @ (p.mean(axis=0) - c) > 0


