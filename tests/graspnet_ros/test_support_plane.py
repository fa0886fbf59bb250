"""support_plane: the table plane moved into the camera frame gives world heights."""

import numpy as np
from scipy.spatial.transform import Rotation

from graspnet_ros.support_plane import heights_above, support_plane_in_camera


def test_heights_in_the_camera_frame_are_world_heights_above_the_table():
    rng = np.random.default_rng(4)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=5).as_matrix()
    T[:3, 3] = [0.3, -0.1, 0.7]
    world = rng.uniform([-0.2, -0.3, 0.1], [0.6, 0.3, 0.5], size=(200, 3))
    cam = (world - T[:3, 3]) @ T[:3, :3]          # inverse transform, row vectors
    plane = support_plane_in_camera(T, support_z=0.2)
    np.testing.assert_allclose(np.linalg.norm(plane[:3]), 1.0)
    np.testing.assert_allclose(heights_above(cam, plane), world[:, 2] - 0.2, atol=1e-12)
