"""A two-finger gripper as line segments, for drawing grasps in the browser view."""

from __future__ import annotations

import numpy as np

FINGER_LENGTH_M = 0.04   # drawn finger length along the approach, past the contact point
TAIL_M = 0.04            # drawn stem behind the palm, against the approach


def gripper_segments(R: np.ndarray, t: np.ndarray, width_m: float, depth_m: float) -> np.ndarray:
    """(5, 2, 3) segment end points of a gripper at grasp (R, t), in t's frame.

    R's columns are approach, closing and finger-thickness (the grasp convention of
    docs/design.md); t is the contact point. The fingers stand at +-width/2 along the closing
    axis and reach depth_m past t along the approach; the palm joins them, the stem shows
    where the hand comes from.
    """
    approach, closing = R[:, 0], R[:, 1]
    half = 0.5 * width_m * closing
    tip = t + depth_m * approach                 # fingertips
    palm = tip - FINGER_LENGTH_M * approach      # where the fingers meet the palm
    tail = palm - TAIL_M * approach
    return np.array([
        [palm + half, tip + half],               # one finger
        [palm - half, tip - half],               # the other
        [palm + half, palm - half],              # the palm
        [palm, tail],                            # the stem
        [t - 0.25 * half, t + 0.25 * half],      # a tick at the contact point
    ])


def score_colours(scores: np.ndarray) -> np.ndarray:
    """(K, 3) uint8 colours from blue (lowest) to red (highest) of scores normalised within
    this list: scores rank one frame's grasps only and are often all close to each other."""
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(s) == 0:
        return np.zeros((0, 3), np.uint8)
    lo, hi = float(s.min()), float(s.max())
    v = (s - lo) / (hi - lo) if hi > lo else np.ones_like(s)
    rgb = np.stack([v, np.zeros_like(v), 1.0 - v], axis=1)
    return (255 * rgb).astype(np.uint8)
