"""ROS message <-> numpy for the executor: poses, candidates, trajectories, the Pick action."""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from grasp_interfaces.action import Pick
from scipy.spatial.transform import Rotation
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.outcome import PickOutcome
from grasp_run.progress import Feedback
from grasp_run.timing import Trajectory
from ros_common.stamps import duration_from_ns, stamp_from_ns


def pose_to_Rt(pose) -> tuple[np.ndarray, np.ndarray]:
    """geometry_msgs/Pose -> (3x3 rotation, translation). A zero quaternion gives NaNs, so
    prepare() rejects the candidate instead of silently using the identity."""
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    t = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
    if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        return np.full((3, 3), np.nan), t
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix(), t


def candidates_from_best(msg) -> list[GraspCandidateIn]:
    """BestGrasp -> candidates in message order; the top-level fields when the list is empty."""
    if len(msg.candidates):
        items = [(c.pose, c.width, c.depth, c.score) for c in msg.candidates]
    else:
        items = [(msg.pose.pose, msg.width, msg.depth, msg.score)]
    out = []
    for pose, width, depth, score in items:
        R, t = pose_to_Rt(pose)
        out.append(GraspCandidateIn(R, t, float(depth), float(width), float(score)))
    return out


def trajectory_to_msg(traj: Trajectory, stamp: Time | None = None) -> JointTrajectory:
    """The planned trajectory as sent: every point, position, velocity and acceleration."""
    msg = JointTrajectory()
    msg.joint_names = list(traj.joint_names)
    if stamp is not None:
        msg.header.stamp = stamp
    for t, q, dq, ddq in zip(traj.times_s, traj.positions, traj.velocities, traj.accelerations):
        pt = JointTrajectoryPoint()
        pt.positions, pt.velocities, pt.accelerations = q.tolist(), dq.tolist(), ddq.tolist()
        pt.time_from_start = duration_from_ns(int(round(t * 1e9)))
        msg.points.append(pt)
    return msg


def trajectory_from_msg(msg: JointTrajectory) -> Trajectory:
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    return Trajectory(times, np.array([list(p.positions) for p in msg.points]),
                      np.array([list(p.velocities) for p in msg.points]),
                      np.array([list(p.accelerations) for p in msg.points]),
                      tuple(msg.joint_names))


def feedback_msg(fb: Feedback) -> Pick.Feedback:
    return Pick.Feedback(stage=fb.stage, detection=fb.detection, candidate=fb.candidate,
                         candidates=fb.candidates, elapsed_s=float(fb.elapsed_s))


def pick_result_msg(outcome: PickOutcome, frame_id: str) -> Pick.Result:
    """The Pick action's result; the chosen candidate's fields stay at -1 / NaN without one."""
    res = Pick.Result(success=outcome.success, message=outcome.message,
                      failed_stage=outcome.failed_stage,
                      stage_names=list(outcome.stage_durations_s),
                      stage_durations_s=[float(v) for v in outcome.stage_durations_s.values()],
                      elapsed_s=float(outcome.elapsed_s),
                      detections_screened=int(outcome.detections_screened),
                      candidate_index=-1, measured_width_m=float("nan"), network_width_m=float("nan"),
                      candidate_score=float("nan"))
    sel = outcome.selection
    if sel is not None:
        res.candidate_index, res.candidate_score = int(sel.index), float(sel.candidate.score)
        res.measured_width_m, res.network_width_m = float(sel.width_m), float(sel.candidate.width_net_m)
        res.grasp_pose = pose_stamped(sel.candidate.R, sel.candidate.t, frame_id, stamp_from_ns(outcome.stamp_ns))
    if outcome.stopped_q is not None:
        res.stopped_joint_positions = [float(v) for v in outcome.stopped_q]
    return res


def pose_stamped(R: np.ndarray, t: np.ndarray, frame_id: str, stamp: Time) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id, msg.header.stamp = frame_id, stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in t)
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    msg.pose.orientation.x, msg.pose.orientation.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = float(z), float(w)
    return msg


# Colours of the planned hand path's three motions, as RViz draws them.
PATH_RGB = {"PRE_GRASP": (0.2, 0.6, 1.0), "APPROACH": (1.0, 0.6, 0.1), "LIFT": (0.3, 0.9, 0.3)}
PATH_LINE_M = 0.004   # line width


def hand_path_markers(paths: dict[str, np.ndarray], frame_id: str, stamp: Time | None = None):
    """visualization_msgs/MarkerArray of the planned hand path: DELETEALL, then one
    LINE_STRIP per motion (name -> (N, 3) points of the grasp point between the fingertips,
    in frame_id), so RViz shows the three motions the executor is about to replay."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
    out.markers[0].header.frame_id = frame_id
    for k, (name, points) in enumerate(paths.items()):
        m = Marker(ns=name.lower(), id=k, type=Marker.LINE_STRIP, action=Marker.ADD)
        m.header.frame_id = frame_id
        if stamp is not None:
            m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        m.scale.x = PATH_LINE_M
        r, g, b = PATH_RGB.get(name, (1.0, 1.0, 1.0))
        m.color = ColorRGBA(r=r, g=g, b=b, a=1.0)
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points]
        out.markers.append(m)
    return out
