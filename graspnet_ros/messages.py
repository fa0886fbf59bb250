"""grasp_interfaces/BestGrasp from the detector's grasp rows."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion
from grasp_interfaces.msg import BestGrasp, GraspCandidate
from scipy.spatial.transform import Rotation

from graspnet_ros import grasp_rows as gr
from panda_description import WORLD_FRAME


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(np.asarray(R, dtype=np.float64).reshape(3, 3)).as_quat()


def candidate_pose(row: np.ndarray) -> Pose:
    qx, qy, qz, qw = (float(v) for v in quaternion_xyzw(row[gr.ROTATION]))
    x, y, z = (float(v) for v in row[gr.TRANSLATION])
    return Pose(position=Point(x=x, y=y, z=z),
                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def best_grasp_msg(rows: np.ndarray, stamp, frame_id: str = WORLD_FRAME) -> BestGrasp:
    """BestGrasp from (K>=1,17) rows, score-descending: top-level = row 0, candidates = all
    rows (candidates[0] equals the top-level fields exactly: both come from one array)."""
    rows = gr.as_rows(rows)
    msg = BestGrasp()
    msg.pose.header.frame_id = frame_id
    msg.pose.header.stamp = stamp
    for row in rows:
        msg.candidates.append(GraspCandidate(pose=candidate_pose(row), width=float(row[gr.WIDTH]),
                                             depth=float(row[gr.DEPTH]), score=float(row[gr.SCORE])))
    msg.pose.pose = candidate_pose(rows[0])    # its own Pose, equal to candidates[0]'s
    top = msg.candidates[0]
    msg.width, msg.depth, msg.score = top.width, top.depth, top.score
    return msg
