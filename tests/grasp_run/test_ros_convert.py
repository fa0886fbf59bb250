"""Message conversion: the trajectory sent is identical to the one planned; clouds; candidates."""

import numpy as np
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation

from grasp_run.ros_convert import (
    candidates_from_best,
    feedback_msg,
    pick_result_msg,
    trajectory_from_msg,
    trajectory_to_msg,
)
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


def test_pick_result_without_a_candidate_marks_it_absent():
    from grasp_run.outcome import PickOutcome
    out = PickOutcome(False, "no feasible candidate", failed_stage="SCREENING",
                      stage_durations_s={"SNAPSHOT": 0.25, "WIDTH": 0.5, "SCREENING": 1.0},
                      elapsed_s=1.8, detections_screened=2)
    res = pick_result_msg(out, "world")
    assert (res.success, res.failed_stage, res.detections_screened) == (False, "SCREENING", 2)
    assert list(res.stage_names) == ["SNAPSHOT", "WIDTH", "SCREENING"]
    assert list(res.stage_durations_s) == [0.25, 0.5, 1.0]
    assert res.candidate_index == -1 and np.isnan(res.measured_width_m)
    assert list(res.stopped_joint_positions) == []


def test_feedback_message_carries_the_candidate():
    from grasp_run.progress import Feedback
    msg = feedback_msg(Feedback("WIDTH", 2, 3, 10, 1.25))
    assert (msg.stage, msg.detection, msg.candidate, msg.candidates, msg.elapsed_s) == ("WIDTH", 2, 3, 10, 1.25)
