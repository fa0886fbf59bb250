"""Voxel down-sampling: the same centroids as open3d, and the first point of each voxel."""

import numpy as np
import open3d as o3d

from ros_common.voxels import voxel_centroids, voxel_first_indices

RNG = np.random.default_rng(0)


def _rows_sorted(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])]


def test_centroids_equal_open3d():
    pts = RNG.uniform([-0.2, -0.3, 0.25], [0.4, 0.3, 0.6], (20000, 3))
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(pts)
    want = np.asarray(pc.voxel_down_sample(0.01).points)
    got = voxel_centroids(pts, 0.01)
    assert got.shape == want.shape
    np.testing.assert_allclose(_rows_sorted(got), _rows_sorted(want), atol=1e-12)


def test_first_indices_keep_the_first_point_of_each_voxel():
    pts = RNG.uniform(-0.05, 0.05, (3000, 3))
    first = {}
    for i, key in enumerate(map(tuple, np.floor(pts / 0.01).astype(int))):
        first.setdefault(key, i)
    np.testing.assert_array_equal(voxel_first_indices(pts, 0.01), sorted(first.values()))


def test_empty_clouds():
    assert voxel_centroids(np.zeros((0, 3)), 0.01).shape == (0, 3)
    assert voxel_first_indices(np.zeros((0, 3)), 0.01).shape == (0,)
