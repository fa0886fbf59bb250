"""Grasp markers: DELETEALL first, seed §4-3 gripper geometry, namespaces, score colours."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.markers import (ARROW_LENGTH, BASE_RGB, gripper_boxes_local, gripper_mesh,
                                  grasp_markers, normalised_scores)


def grasp_row(score, R, t, width=0.05, depth=0.02):
    return np.concatenate([[score, width, 0.02, depth], np.asarray(R).reshape(9), t, [-1]])


def test_boxes_match_plot_gripper_pro_max():
    boxes = gripper_boxes_local(width=0.06, depth=0.03)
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
    """DESIGN: the finger centroids' line is R column 1 (dot ±1), orthogonal to column 2."""
    R = Rotation.from_euler("zyx", [0.7, -0.4, 1.2]).as_matrix()
    t = np.array([0.4, 0.1, 0.25])
    verts, parts = gripper_mesh(t, R, width=0.05, depth=0.02)
    assert verts.shape == (144, 3)
    parts = np.array(parts)
    d = verts[parts == "right"].mean(axis=0) - verts[parts == "left"].mean(axis=0)
    d /= np.linalg.norm(d)
    assert abs(d @ R[:, 1]) == pytest.approx(1.0, abs=1e-9)
    assert abs(d @ R[:, 2]) == pytest.approx(0.0, abs=1e-9)


def test_marker_array_layout_and_colours():
    from visualization_msgs.msg import Marker

    rows = [grasp_row(s, Rotation.random(random_state=i).as_matrix(), [0.3 + 0.01 * i, 0, 0.3])
            for i, s in enumerate([0.95, 0.94, 0.90])]
    arr = grasp_markers(np.array(rows), "world")
    m = arr.markers
    assert m[0].action == Marker.DELETEALL and len(m) == 1 + 2 * 3
    assert all(x.header.frame_id == "world" for x in m)
    assert [(x.ns, x.type) for x in m[1:3]] == [("gripper_best", Marker.TRIANGLE_LIST),
                                                ("grasp_best", Marker.ARROW)]
    assert {x.ns for x in m[3:]} == {"gripper", "grasp"}
    assert len({(x.ns, x.id) for x in m[1:]}) == 6
    arrows = [x for x in m[1:] if x.type == Marker.ARROW]
    # normalised within the frame: the best is pure red, the lowest pure blue
    assert (arrows[0].color.r, arrows[0].color.b) == (1.0, 0.0)
    assert (arrows[-1].color.r, arrows[-1].color.b) == (0.0, 1.0)
    for arrow, row in zip(arrows, rows):
        a, b = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        np.testing.assert_allclose(b, row[13:16])
        np.testing.assert_allclose(b - a, ARROW_LENGTH * row[4:13].reshape(3, 3)[:, 0], atol=1e-12)
    gripper = m[1]
    assert len(gripper.points) == len(gripper.colors) == 144
    warm = [c for c in gripper.colors if (c.r, c.g, c.b) == pytest.approx(BASE_RGB)]
    assert len(warm) == 36                                  # the finger base only


def test_empty_and_equal_scores():
    assert len(grasp_markers(np.empty((0, 17))).markers) == 1
    np.testing.assert_array_equal(normalised_scores([0.5, 0.5]), [1.0, 1.0])
