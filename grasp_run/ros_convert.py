"""ROS message <-> numpy for the executor: stamps, poses, candidates, trajectories.

Clouds go through graspnet_ros.pointcloud, shared with the detector.
"""

import numpy as np
from builtin_interfaces.msg import Time
from scipy.spatial.transform import Rotation
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.timing import Trajectory
from panda_description import FINGER_JOINTS
from ros_common.stamps import duration_from_ns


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


def gripper_msg(position_m: float, effort_n: float, duration_s: float,
                stamp: Time | None = None) -> JointTrajectory:
    """Both fingers to position_m [m each] in duration_s, at most effort_n of grip force."""
    msg = JointTrajectory()
    msg.joint_names = list(FINGER_JOINTS)
    if stamp is not None:
        msg.header.stamp = stamp
    pt = JointTrajectoryPoint()
    pt.positions = [float(position_m)] * 2
    pt.effort = [float(effort_n)] * 2
    pt.time_from_start = duration_from_ns(int(round(duration_s * 1e9)))
    msg.points.append(pt)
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
