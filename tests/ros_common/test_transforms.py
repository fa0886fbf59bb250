"""Rigid transforms of point arrays."""

import numpy as np

from ros_common.transforms import invert_transform, transform_points

PTS = np.random.default_rng(7).uniform(-1.0, 1.0, size=(12, 3)).astype(np.float32)


def test_transform_points_and_inverse():
    from scipy.spatial.transform import Rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    T[:3, 3] = [0.4, -0.2, 0.7]
    out = transform_points(PTS, T)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, PTS @ T[:3, :3].T + T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(transform_points(out, invert_transform(T)), PTS, atol=1e-6)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-12)
