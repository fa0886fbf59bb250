"""Voxel down-sampling: the same centroids as open3d, and the first point of each voxel."""

import numpy as np
import open3d as o3d

from ros_common.voxels import voxel_centroids, voxel_first_indices, voxel_groups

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


def test_counting_and_unique_group_alike(monkeypatch):
    """The dense counting path (a compact box) and np.unique's give the same groups and
    centroids, bit for bit, on a camera-like cloud with many points per voxel."""
    from ros_common import voxels

    pts = np.concatenate([RNG.uniform([-0.3, -0.3, 0.3], [0.3, 0.3, 0.31], (40000, 3)),
                          RNG.uniform([-0.05, -0.05, 0.2], [0.05, 0.05, 0.3], (10000, 3))])
    dense = voxels.voxel_groups(pts, 0.005), voxels.voxel_centroids(pts, 0.005)
    monkeypatch.setattr(voxels, "DENSE_CELLS_PER_POINT", 0)
    monkeypatch.setattr(voxels, "DENSE_CELLS_FLOOR", 0)
    unique = voxels.voxel_groups(pts, 0.005), voxels.voxel_centroids(pts, 0.005)
    for got, want in zip(dense[0], unique[0]):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(dense[1], unique[1])


def test_a_sparse_wide_cloud_takes_the_unique_path():
    """Two points 100 m apart at 1 mm: a dense count would need 1e15 cells."""
    pts = np.array([[0.0, 0.0, 0.0], [100.0, 100.0, 100.0], [100.0, 100.0, 100.0002]])
    inverse, counts = voxel_groups(pts, 0.001)
    np.testing.assert_array_equal(inverse, [0, 1, 1])
    np.testing.assert_array_equal(counts, [1, 2])
