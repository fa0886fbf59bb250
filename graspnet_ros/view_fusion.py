"""Clouds of one scene from several camera poses, kept per pose and merged in world.

A single depth view of a flat object shows little more than its top face; a second view from
elsewhere adds its sides. `ViewMemory` keeps the newest cloud of each of the last few camera
poses where the camera stood still (a cloud taken while the arm moves would smear the
merge with a pose that is only approximately right), each already placed in world at its
own stamp; `merged` voxel-merges them into one world cloud for the detector.

The memory knows nothing about the scene changing: the caller empties it when objects may
have moved (the executor turns fusion on for a look-around and off again when a pick starts
or the arm resets; graspnet_ros.pipeline empties it whenever `fuse_views` changes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ros_common.voxels import voxel_first_indices

STILL_SHIFT_M = 0.005      # two clouds whose camera poses differ less: the camera stood still
STILL_TURN_RAD = 0.01      # (about 0.6 degrees)


@dataclass(frozen=True)
class View:
    """One cloud placed in world: its stamp [ns], the camera's pose (4x4) and its points
    (N,3) float32 in world, already cropped."""

    stamp_ns: int
    T_world_cam: np.ndarray
    points_world: np.ndarray


def same_pose(T_a: np.ndarray, T_b: np.ndarray, max_shift_m: float = STILL_SHIFT_M,
              max_turn_rad: float = STILL_TURN_RAD) -> bool:
    """Whether two 4x4 poses differ by less than max_shift_m and max_turn_rad."""
    shift = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    cos = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    return shift < max_shift_m and float(np.arccos(np.clip(cos, -1.0, 1.0))) < max_turn_rad


class ViewMemory:
    """The newest cloud of each of the last `max_views` still camera poses."""

    def __init__(self, max_views: int):
        if max_views < 1:
            raise ValueError(f"max_views must be at least 1, got {max_views}")
        self.max_views = max_views
        self.views: list[View] = []          # oldest first
        self._previous: View | None = None   # the cloud offered last, kept or not

    def __len__(self) -> int:
        return len(self.views)

    def offer(self, view: View) -> bool:
        """Keeps `view` when the camera stood still since the cloud offered before it (same
        pose): it replaces the newest view of that pose, or becomes a new view and the
        oldest beyond max_views is forgotten. Returns whether it was kept."""
        previous, self._previous = self._previous, view
        if previous is None or not same_pose(previous.T_world_cam, view.T_world_cam):
            return False
        if self.views and same_pose(self.views[-1].T_world_cam, view.T_world_cam):
            self.views[-1] = view
        else:
            self.views = (self.views + [view])[-self.max_views:]
        return True

    def merged(self, voxel_m: float) -> np.ndarray:
        """(M,3) float32 world points of every view, one per voxel_m cell (newest view's
        point first); all points when voxel_m is 0."""
        if not self.views:
            return np.zeros((0, 3), np.float32)
        points = np.concatenate([v.points_world for v in reversed(self.views)]).astype(np.float32)
        if voxel_m <= 0:
            return points
        return points[voxel_first_indices(points, voxel_m)]
