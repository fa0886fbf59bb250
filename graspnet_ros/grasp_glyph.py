"""The drawn gripper: graspnetAPI's `plot_gripper_pro_max` model, for RViz markers and PNGs.

Four boxes (left finger, right finger, finger base, tail): finger thickness 0.004 m along
local z, finger width 0.004 m, tail 0.04 m, finger base 0.02 m behind the grasp point, in
the grasp frame (x = approach = R[:, 0], y = closing axis = R[:, 1], z = thickness =
R[:, 2]; origin = the grasp point t). It shows a grasp's pose and width; it is not the
Panda hand (graspnet_ros.gripper is, for collision checks). ``BOX_TRIANGLES``,
``BOX_EDGES`` and ``BOX_FACES`` index each box's (8, 3) corner array.
"""

from __future__ import annotations

import numpy as np

GRIPPER_HEIGHT = 0.004  # finger thickness (local z)
FINGER_WIDTH = 0.004  # finger width (local y)
TAIL_LENGTH = 0.04  # wrist stub behind the base
DEPTH_BASE = 0.02  # finger base to the grasp point

# Corner order of graspnetAPI's create_mesh_box(w, h, d): (x, y, z) in {0, w} x {0, h} x {0, d}
_UNIT_BOX = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1],
                      [0, 1, 0], [1, 1, 0], [0, 1, 1], [1, 1, 1]], dtype=np.float64)
# Its triangles (outward-facing), as in create_mesh_box.
BOX_TRIANGLES = np.array([[4, 7, 5], [4, 6, 7], [0, 2, 4], [2, 6, 4],
                          [0, 1, 2], [1, 3, 2], [1, 5, 7], [1, 7, 3],
                          [2, 3, 7], [2, 7, 6], [0, 4, 1], [1, 4, 5]], dtype=np.int64)
# The 12 edges of the box: corners differing in exactly one coordinate.
BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)
                      if np.abs(_UNIT_BOX[i] - _UNIT_BOX[j]).sum() == 1], dtype=np.int64)
# The 6 faces as corner loops (for filled polygons).
BOX_FACES = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 2, 6, 4],
                      [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6]], dtype=np.int64)
PART_NAMES = ("left", "right", "base", "tail")
# Shape, not score, is what the gripper's boxes show: neutral grey fingers, a darker tail,
# a warm finger base; the score colour goes on the approach arrow or outline.
PART_RGB = {"left": (0.62, 0.62, 0.64), "right": (0.62, 0.62, 0.64),
            "base": (0.95, 0.55, 0.15), "tail": (0.40, 0.40, 0.42)}


def _box(size: tuple[float, float, float], offset: tuple[float, float, float]) -> np.ndarray:
    return _UNIT_BOX * np.asarray(size, dtype=np.float64) + np.asarray(offset, dtype=np.float64)


def gripper_boxes_local(width: float, depth: float, *, height: float = GRIPPER_HEIGHT,
                        finger_width: float = FINGER_WIDTH, tail_length: float = TAIL_LENGTH,
                        depth_base: float = DEPTH_BASE) -> list[np.ndarray]:
    """The four (8, 3) corner arrays in the grasp frame, in PART_NAMES order.

    Exactly plot_gripper_pro_max's offsets: the fingers' inner faces at y = +-width/2, their
    tips at x = depth, their backs at x = -(depth_base + finger_width); the base spans the
    opening between them; the tail sticks out behind the base, centred on y = 0.
    """
    back = depth_base + finger_width
    finger_len = depth + back
    return [
        _box((finger_len, finger_width, height), (-back, -width / 2 - finger_width, -height / 2)),
        _box((finger_len, finger_width, height), (-back, width / 2, -height / 2)),
        _box((finger_width, width, height), (-back, -width / 2, -height / 2)),
        _box((tail_length, finger_width, height), (-tail_length - back, -finger_width / 2, -height / 2)),
    ]


def gripper_boxes(R: np.ndarray, t: np.ndarray, width: float, depth: float, **dims) -> list[np.ndarray]:
    """The four (8, 3) corner arrays in the parent frame, in PART_NAMES order.

    R's column 0 is the approach axis, column 1 the closing axis, column 2 the thickness;
    a local corner v maps to ``R @ v + t``. ``dims`` overrides height / finger_width /
    tail_length / depth_base (metres).
    """
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    t = np.asarray(t, dtype=np.float64).reshape(3)
    return [box @ R.T + t for box in gripper_boxes_local(float(width), float(depth), **dims)]


def gripper_mesh(center, R, width: float, depth: float) -> tuple[np.ndarray, list[str]]:
    """Triangle-list vertices (4 boxes x 12 triangles x 3 = 144, 3) in the parent frame,
    and the part name of each vertex."""
    verts, parts = [], []
    for part, corners in zip(PART_NAMES, gripper_boxes(R, center, width, depth)):
        tri = corners[BOX_TRIANGLES].reshape(-1, 3)
        verts.append(tri)
        parts += [part] * len(tri)
    return np.concatenate(verts), parts
