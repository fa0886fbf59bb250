"""RViz markers for the top-K grasps of one frame (seed §4-3, graspnetAPI plot_gripper_pro_max).

Each grasp is drawn as two markers:
- the gripper: four boxes (left finger, right finger, finger base, tail) as one
  TRIANGLE_LIST, with exactly the geometry of graspnetAPI's `plot_gripper_pro_max`
  (finger thickness 0.004 along local z, finger width 0.004, tail 0.04, finger base 0.02
  behind the contact point; the fingers sit at ±(width/2) along local y = R column 1, the
  closing axis). Shape, not score, is what the gripper shows: neutral grey in two shades,
  the finger base in a warm colour;
- a 0.06 m ARROW along the approach axis (R column 0), ending at the grasp point, coloured
  by the score normalised within this frame's top-K (blue = lowest, red = highest). Scores
  are per-frame regression values, often all above 0.9: an absolute colour map would
  saturate.

Namespaces `gripper` / `grasp` hold the candidates after the first, `gripper_best` /
`grasp_best` the top-1, so RViz can show the best one alone. The array always starts with a
DELETEALL so nothing of the previous frame stays.

Geometry is plain numpy (`gripper_mesh`, on graspnet_ros.pictures' box definition, so RViz and
the PNG renders draw the same gripper); `grasp_markers` builds the message.
"""

from __future__ import annotations

import numpy as np

from graspnet_ros.pictures import BOX_TRIANGLES as _BOX_TRIANGLES
from graspnet_ros.pictures import (DEPTH_BASE, FINGER_WIDTH, GRIPPER_HEIGHT,  # noqa: F401
                                   TAIL_LENGTH)
from graspnet_ros.pictures import gripper_boxes_local as _boxes_local

ARROW_LENGTH = 0.06      # approach arrow [m]
ARROW_SHAFT = 0.005      # shaft diameter: just wider than the 0.004 tail it runs along
ARROW_HEAD = (0.010, 0.015)  # head diameter, head length

FINGER_RGB = (0.62, 0.62, 0.64)   # neutral grey
TAIL_RGB = (0.40, 0.40, 0.42)     # darker grey
BASE_RGB = (0.95, 0.55, 0.15)     # warm finger base
PART_RGB = {"left": FINGER_RGB, "right": FINGER_RGB, "base": BASE_RGB, "tail": TAIL_RGB}


def gripper_boxes_local(width: float, depth: float) -> dict[str, np.ndarray]:
    """The four boxes' 8 corners each, in the grasp frame (x approach, y closing, z thickness).

    The geometry is graspnet_ros.pictures' (one definition for the PNG renders and RViz)."""
    boxes = _boxes_local(float(width), float(depth))
    return dict(zip(("left", "right", "base", "tail"), boxes))


def gripper_mesh(center, R, width: float, depth: float) -> tuple[np.ndarray, list[str]]:
    """Triangle-list vertices (4 boxes x 12 triangles x 3 = 144, 3) in the parent frame,
    and the part name of each vertex ("left", "right", "base", "tail")."""
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    center = np.asarray(center, dtype=np.float64).reshape(3)
    verts, parts = [], []
    for part, corners in gripper_boxes_local(float(width), float(depth)).items():
        tri = corners[_BOX_TRIANGLES].reshape(-1, 3)
        verts.append(tri)
        parts += [part] * len(tri)
    local = np.concatenate(verts)
    return local @ R.T + center, parts


def normalised_scores(scores) -> np.ndarray:
    """Scores mapped to [0, 1] within this list (all 1.0 when they are all equal)."""
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(s) == 0:
        return s
    lo, hi = float(s.min()), float(s.max())
    if not hi > lo:
        return np.ones_like(s)
    return (s - lo) / (hi - lo)


def score_rgb(v: float) -> tuple[float, float, float]:
    """graspnetAPI's map: red for high, blue for low."""
    v = float(np.clip(v, 0.0, 1.0))
    return (v, 0.0, 1.0 - v)


def grasp_markers(grasps: np.ndarray, frame_id: str = "world", stamp=None):
    """visualization_msgs/MarkerArray for (K,17) graspnetAPI rows in frame_id, score-descending
    (row 0 is drawn as the best). Starts with DELETEALL."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    grasps = np.asarray(grasps, dtype=np.float64).reshape(-1, 17)
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    if stamp is not None:
        clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    levels = normalised_scores(grasps[:, 0])
    palette = {part: ColorRGBA(r=c[0], g=c[1], b=c[2], a=1.0) for part, c in PART_RGB.items()}
    for i, g in enumerate(grasps):
        score, width, depth = g[0], g[1], g[3]
        R, t = g[4:13].reshape(3, 3), g[13:16]
        best = i == 0
        verts, parts = gripper_mesh(t, R, width, depth)

        gripper = Marker()
        gripper.header = clear.header
        gripper.ns = "gripper_best" if best else "gripper"
        gripper.id = i
        gripper.type = Marker.TRIANGLE_LIST
        gripper.action = Marker.ADD
        gripper.pose.orientation.w = 1.0
        gripper.scale.x = gripper.scale.y = gripper.scale.z = 1.0
        gripper.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        gripper.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in verts]
        gripper.colors = [palette[part] for part in parts]
        out.markers.append(gripper)

        arrow = Marker()
        arrow.header = clear.header
        arrow.ns = "grasp_best" if best else "grasp"
        arrow.id = i
        arrow.type = Marker.ARROW
        arrow.action = Marker.ADD
        arrow.pose.orientation.w = 1.0
        start = t - ARROW_LENGTH * R[:, 0]
        arrow.points = [Point(x=float(start[0]), y=float(start[1]), z=float(start[2])),
                        Point(x=float(t[0]), y=float(t[1]), z=float(t[2]))]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = ARROW_SHAFT, ARROW_HEAD[0], ARROW_HEAD[1]
        r, gg, b = score_rgb(levels[i])
        arrow.color = ColorRGBA(r=r, g=gg, b=b, a=1.0)
        out.markers.append(arrow)
    return out
