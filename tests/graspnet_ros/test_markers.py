"""Grasp markers: DELETEALL first, namespaces, score colours."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.grasp_glyph import PART_RGB
from graspnet_ros.markers import ARROW_LENGTH, grasp_markers, normalised_scores


def grasp_row(score, R, t, width=0.05, depth=0.02):
    return np.concatenate([[score, width, 0.02, depth], np.asarray(R).reshape(9), t, [-1]])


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
    warm = [c for c in gripper.colors if (c.r, c.g, c.b) == pytest.approx(PART_RGB["base"])]
    assert len(warm) == 36                                  # the finger base only


def test_empty_and_equal_scores():
    assert len(grasp_markers(np.empty((0, 17))).markers) == 1
    np.testing.assert_array_equal(normalised_scores([0.5, 0.5]), [1.0, 1.0])
