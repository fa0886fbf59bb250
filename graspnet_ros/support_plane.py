"""The support plane (table top) in the camera frame, and heights of points above it.

The detector uses it as a prior on objectness: a seed that stands clearly above the table is
on an object, even where the network's objectness head misses it (thin, flat objects, which
our training data under-represents; README, "The embedded model").
"""

from __future__ import annotations

import numpy as np


def support_plane_in_camera(T_world_cam: np.ndarray, support_z: float) -> np.ndarray:
    """(4,) plane [n, d] in the camera frame with unit normal n along world +z: the height
    of a camera-frame point p above the horizontal plane z = support_z (world, m) is n.p + d."""
    T = np.asarray(T_world_cam, dtype=np.float64)
    # world z of p_cam is R[2] . p_cam + t_z
    return np.concatenate([T[2, :3], [T[2, 3] - support_z]])


def heights_above(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N,) signed height [m] of (N, 3) points above a plane [n, d] with unit normal n."""
    plane = np.asarray(plane, dtype=np.float64)
    return np.asarray(points, dtype=np.float64) @ plane[:3] + plane[3]
