"""prepare(): hand orientation, closing axis, grasp/hover/lift poses."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_harness import scenes
from grasp_run.grasp_pose import GraspCandidateIn, hand_rotation, prepare
from grasp_run.params import ExecutorParams
from panda_description import HAND_TO_FINGERTIP_M

P = ExecutorParams()


def test_hand_rotation_is_right_handed_and_maps_axes():
    R = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    H = hand_rotation(R)
    assert np.allclose(H.T @ H, np.eye(3)) and np.isclose(np.linalg.det(H), 1.0)
    assert np.allclose(H[:, 2], R[:, 0])   # hand z = approach
    assert np.allclose(H[:, 1], R[:, 1])   # hand y = closing


def test_poses_along_approach_and_lift_in_world_z():
    R = Rotation.from_euler("y", 0.6).as_matrix() @ scenes.top_grasp_R((0, 1, 0))
    c = GraspCandidateIn(R, np.array([0.5, 0.1, 0.25]), 0.03, 0.07, 1.2)
    g, why = prepare(c, P)
    assert why == "ok"
    tip = g.grasp_pos + g.approach * HAND_TO_FINGERTIP_M
    assert np.allclose(tip, c.t + g.approach * 0.03)
    assert np.allclose(g.grasp_pos - g.hover_pos, g.approach * P.approach_dist_m)
    assert np.allclose(g.lift_pos - g.grasp_pos, [0, 0, P.lift_height_m])


def test_missing_depth_uses_default_and_bad_orientation_rejected():
    g, _ = prepare(GraspCandidateIn(scenes.top_grasp_R(), np.zeros(3), 0.0, 0.0, 1.0), P)
    assert g.depth_m == P.default_depth_m
    bad, why = prepare(GraspCandidateIn(np.eye(3) * 2, np.zeros(3), 0.02, 0.0, 1.0), P)
    assert bad is None and "orthonormal" in why
    nan, why = prepare(GraspCandidateIn(np.full((3, 3), np.nan), np.zeros(3), 0.02, 0, 1), P)
    assert nan is None and "finite" in why


@pytest.mark.parametrize("yaw", [0.0, 0.7, np.pi / 2])
def test_fingers_close_along_the_narrow_axis(planner, yaw):
    """Object narrow in one direction only: a 30 x 60 mm box rotated by yaw about z.

    The closing axis R[:,1] is the box's narrow axis. At the hand pose from prepare(), the
    two finger frames (FK of the real model) must lie on that axis, 80 mm apart, and the
    width measured along R[:,1] must be the narrow 30 mm, not the 60 mm.
    """
    from grasp_run.width_scan import measure_width
    narrow_axis = np.array([-np.sin(yaw), np.cos(yaw), 0.0])   # box local y rotated
    box = scenes.box((0.45, 0.0), (0.06, 0.03, 0.04), rot_z=yaw)
    R = scenes.top_grasp_R(narrow_axis)
    c = GraspCandidateIn(R, np.array([0.45, 0.0, 0.24]), 0.02, 0.05, 1.0)
    g, _ = prepare(c, P)
    kin, ik = planner.kin, planner.ik
    T = g.pose(g.hand_R, g.grasp_pos)
    sols = ik.solve(T, [kin.config.observation_q])
    assert sols, "top-down grasp in front of the robot must be reachable"
    left = kin.fk(sols[0], "panda_leftfinger")[:3, 3]
    right = kin.fk(sols[0], "panda_rightfinger")[:3, 3]
    finger_dir = (left - right) / np.linalg.norm(left - right)
    assert abs(finger_dir @ narrow_axis) > 0.999
    assert np.linalg.norm(left - right) == pytest.approx(0.08, abs=1e-4)
    w = measure_width(np.vstack([box, scenes.table()]), R, c.t, 0.02, P)
    assert abs(w.width_m - 0.03) <= 0.001
