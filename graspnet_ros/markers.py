"""RViz markers for the top-K grasps of one frame.

Each grasp is drawn as two markers:
- the gripper of graspnet_ros.grasp_glyph (graspnetAPI's `plot_gripper_pro_max`: the
  fingers at +-(width/2) along R column 1, the closing axis) as one TRIANGLE_LIST, in its
  part colours;
- a 0.06 m ARROW along the approach axis (R column 0), ending at the grasp point, coloured
  by the score normalised within this frame's top-K (blue = lowest, red = highest). Scores
  are per-frame regression values, often all above 0.9: an absolute colour map would
  saturate.

Namespaces `gripper` / `grasp` hold the candidates after the first, `gripper_best` /
`grasp_best` the top-1, so RViz can show the best one alone. The array always starts with a
DELETEALL so nothing of the previous frame stays.

`grasp_markers` builds the message; the geometry is the PNG renders' too.
"""

from __future__ import annotations

import numpy as np

from graspnet_ros import grasp_rows as gr
from graspnet_ros.grasp_glyph import PART_RGB, gripper_mesh

ARROW_LENGTH = 0.06      # approach arrow [m]
ARROW_SHAFT = 0.005      # shaft diameter: just wider than the 0.004 tail it runs along
ARROW_HEAD = (0.010, 0.015)  # head diameter, head length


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

    grasps = gr.as_rows(grasps)
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    if stamp is not None:
        clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    levels = normalised_scores(grasps[:, gr.SCORE])
    palette = {part: ColorRGBA(r=c[0], g=c[1], b=c[2], a=1.0) for part, c in PART_RGB.items()}
    for i, g in enumerate(grasps):
        width, depth = g[gr.WIDTH], g[gr.DEPTH]
        R, t = g[gr.ROTATION].reshape(3, 3), g[gr.TRANSLATION]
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
