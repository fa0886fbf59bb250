"""The Franka Panda hand as boxes in the grasp frame, for labels and the detector's hand filter.

Grasp frame (the design notes in docs/): x = approach (into the object), y = closing axis,
z = finger-thickness axis; the origin is the grasp point t. With depth d the fingertips
lie at x = d, i.e. d beyond the grasp point along the approach (graspnetAPI's gripper).

Dimensions are measured from pybullet_data/franka_panda (meshes/collision/finger.obj and
hand.obj, finger joints at hand z = 0.0584 m):

- finger: hand z 0.0584..0.1122 (0.0538 long). Its inner 0.026 m (the pad, towards the
  tip) is 0.014 m thick along the closing axis; the root part is set back 2.5 mm from the
  inner face and reaches 0.0264 m out. Both are 0.021 m wide along the thickness axis.
- hand housing: hand z -0.026..0.066, i.e. it starts 0.046 m behind the fingertips;
  0.208 m along the closing axis, 0.063 m along the thickness axis.
- opening: each finger travels 0..0.04 m, the hand opens 0.08 m. Labels assume the
  executor's habit: approach fully open, then close.
- the approach corridor: the hand and fingers come in along the approach axis from
  `approach_dist` behind the grasp pose, so the hand box is extended backwards by it.

The eye-in-hand camera (config/robot.yaml, 78 mm beside the flange along the hand's x) is
not part of the model: a grasp and its 180-degree twin about the approach axis are the same
label, and the executor can pick the twin that keeps the camera away from obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GripperModel:
    """Parallel-jaw gripper geometry [m]. See the module docstring for the frame."""

    max_width: float = 0.08          # full opening between the finger pads
    finger_length: float = 0.0538    # fingertip to finger root along the approach
    pad_length: float = 0.026        # the thin tip part of the finger
    pad_thickness: float = 0.014     # along the closing axis
    root_setback: float = 0.0025     # root part's inner face behind the pad's inner face
    root_thickness: float = 0.0239   # root part along the closing axis
    finger_height: float = 0.021     # along the thickness axis (z)
    hand_front: float = 0.046        # hand housing starts this far behind the fingertips
    hand_length: float = 0.092       # hand housing along the approach
    hand_half_width: float = 0.104   # along the closing axis
    hand_half_height: float = 0.0316  # along the thickness axis
    approach_dist: float = 0.05      # corridor behind the hand swept while approaching
    clearance: float = 0.0025        # free space each side needed when the fingers come in open

    @property
    def max_grasp_width(self) -> float:
        """Widest object cross-section (contact to contact) the open fingers pass around."""
        return self.max_width - 2 * self.clearance

    def boxes(self, depth: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Collision boxes (lo, hi corners in the grasp frame) with the fingers fully open.

        'left'/'right' are the two fingers split into pad and root parts; 'hand' is the
        housing plus the approach corridor. 'closing' is the space between the pads, which
        other objects must not occupy (the grasp would pinch them or push them away).
        """
        w2 = self.max_width / 2
        h2 = self.finger_height / 2
        tip, root = depth, depth - self.finger_length
        pad_back = depth - self.pad_length
        out = {}
        for side, s in (("left", -1.0), ("right", 1.0)):
            pad_y = sorted((s * w2, s * (w2 + self.pad_thickness)))
            root_y = sorted((s * (w2 + self.root_setback), s * (w2 + self.root_setback + self.root_thickness)))
            out[f"{side}_pad"] = (np.array([pad_back, pad_y[0], -h2]), np.array([tip, pad_y[1], h2]))
            out[f"{side}_root"] = (np.array([root, root_y[0], -h2]), np.array([pad_back, root_y[1], h2]))
        hx1 = depth - self.hand_front
        hx0 = hx1 - self.hand_length - self.approach_dist
        out["hand"] = (np.array([hx0, -self.hand_half_width, -self.hand_half_height]),
                       np.array([hx1, self.hand_half_width, self.hand_half_height]))
        out["closing"] = (np.array([root, -w2, -h2]), np.array([tip, w2, h2]))
        return out

    def box_corners(self, depth: float, include_closing: bool = False) -> np.ndarray:
        """(K*8, 3) corners of the solid boxes (not 'closing' unless asked) in the grasp frame."""
        corners = []
        for name, (lo, hi) in self.boxes(depth).items():
            if name == "closing" and not include_closing:
                continue
            for i in range(8):
                corners.append([hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]])
        return np.asarray(corners)

    def reach(self, depth_max: float = 0.04) -> float:
        """Radius around the grasp point that contains every box for depths <= depth_max."""
        return float(max(np.linalg.norm(self.box_corners(d), axis=1).max() for d in (0.0, depth_max)))


PANDA_GRIPPER = GripperModel()
