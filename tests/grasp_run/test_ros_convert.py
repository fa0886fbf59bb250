"""Message conversion: the trajectory sent is identical to the one planned; clouds; candidates."""

import numpy as np
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation

from grasp_run.ros_convert import candidates_from_best, gripper_msg, trajectory_from_msg, trajectory_to_msg
from grasp_run.timing import time_joint_path


def test_trajectory_sent_is_the_trajectory_planned(params):
    wp = np.array([[0, -0.785, 0, -2.356, 0, 1.571, 0.785], [0.3, -0.5, 0.1, -2.0, 0.1, 1.8, 0.5]])
    planned = time_joint_path(wp, params)
    msg = trajectory_to_msg(planned)
    back = trajectory_from_msg(msg)
    assert list(msg.joint_names) == list(planned.joint_names)
    assert np.array_equal(back.positions, planned.positions)
    assert np.array_equal(back.velocities, planned.velocities)
    assert np.array_equal(back.accelerations, planned.accelerations)
    ns = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points]
    assert ns == [int(round(t * 1e9)) for t in planned.times_s]
    assert np.abs(back.times_s - planned.times_s).max() < 1e-12


def test_candidates_list_or_top_level():
    from grasp_interfaces.msg import BestGrasp, GraspCandidate
    R = Rotation.from_euler("xyz", [0.1, 0.2, 0.3])
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = 0.5, 0.1, 0.25
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = R.as_quat().tolist()
    bg = BestGrasp()
    bg.pose.pose, bg.width, bg.depth, bg.score = pose, 0.05, 0.02, 1.5
    one = candidates_from_best(bg)
    assert len(one) == 1 and np.allclose(one[0].R, R.as_matrix()) and one[0].score == 1.5
    bg.candidates = [GraspCandidate(pose=pose, width=0.04, depth=0.03, score=s) for s in (2.0, 1.0)]
    two = candidates_from_best(bg)
    assert [c.score for c in two] == [2.0, 1.0] and np.isclose(two[0].depth_m, 0.03)
    bg.candidates[0].pose.orientation.w = 0.0
    bg.candidates[0].pose.orientation.x = bg.candidates[0].pose.orientation.y = 0.0
    bg.candidates[0].pose.orientation.z = 0.0
    assert np.isnan(candidates_from_best(bg)[0].R).all()


def test_gripper_message():
    msg = gripper_msg(0.0245, 20.0, 1.0)
    assert list(msg.joint_names) == ["panda_finger_joint1", "panda_finger_joint2"]
    assert list(msg.points[0].positions) == [0.0245, 0.0245] and msg.points[0].effort[0] == 20.0
