"""Connected components of a point cloud on a voxel grid: one label per separate piece."""

import numpy as np
from scipy import ndimage


def grid_labels(points: np.ndarray, cell_m: float) -> np.ndarray:
    """Label (>= 1) of each point's component; occupied cells join their 26 neighbours."""
    if len(points) == 0:
        return np.zeros(0, dtype=int)
    keys = np.floor((points - points.min(axis=0)) / cell_m).astype(np.int64)
    grid = np.zeros(keys.max(axis=0) + 1, dtype=bool)
    grid[tuple(keys.T)] = True
    labelled, _ = ndimage.label(grid, structure=np.ones((3, 3, 3)))
    return labelled[tuple(keys.T)]
