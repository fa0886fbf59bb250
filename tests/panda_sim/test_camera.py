"""Depth camera geometry: intrinsics, FK-derived view, back-projection, noise (no ROS)."""

import numpy as np
import pytest

from panda_description import HAND_FRAME, PandaKinematics, load_robot_config
from panda_sim.depth_camera import CameraIntrinsics, DepthCamera, DepthNoise
from panda_sim.scene import Scene
from panda_sim.world import ObjectSpec, TableSpec, World, load_world


@pytest.fixture(scope="module")
def setup():
    cfg = load_robot_config()
    s = Scene(load_world("pick_place"), observation_q=cfg.observation_q)
    yield s, PandaKinematics(cfg), cfg
    s.close()


def to_world(pts, T):
    return pts.astype(float) @ T[:3, :3].T + T[:3, 3]


def test_intrinsics_from_vfov():
    intr = CameraIntrinsics.from_vfov(640, 480, 58.0)
    assert intr.fx == intr.fy == pytest.approx(240 / np.tan(np.radians(29)))
    assert (intr.cx, intr.cy) == (319.5, 239.5)


def test_pybullet_hand_matches_pinocchio_fk(setup):
    s, kin, cfg = setup
    q = s.joint_state()[0]
    np.testing.assert_allclose(s.link_pose(HAND_FRAME), kin.fk(q[:7]), atol=1e-6)


def test_cloud_in_world_puts_table_and_tops_right(setup):
    s, kin, cfg = setup
    cam = DepthCamera(CameraIntrinsics.from_vfov(), noise=DepthNoise(enabled=True), seed=1)
    q = s.joint_state()[0]
    T = kin.camera_pose(q[:7])
    assert T[2, 3] - 0.2 == pytest.approx(0.35, abs=0.01)     # 0.35 m above the table
    assert T[:3, 2] @ [0, 0, -1] > np.cos(np.radians(2))      # looking almost straight down
    W = to_world(cam.capture(s.client, T), T)
    assert np.isfinite(W).all() and len(W) > 250_000
    gt = s.ground_truth()
    far = np.ones(len(W), bool)
    for g in gt:
        far &= np.hypot(W[:, 0] - g["pose"][0, 3], W[:, 1] - g["pose"][1, 3]) > 0.06
    table = W[far & (np.abs(W[:, 2] - 0.2) < 0.01)]
    assert np.median(table[:, 2]) == pytest.approx(0.200, abs=0.0005)
    for g in gt:
        c = g["pose"][:3, 3]
        top = W[np.hypot(W[:, 0] - c[0], W[:, 1] - c[1]) < 0.01]
        assert np.median(top[:, 2]) == pytest.approx(g["top_z"], abs=0.002), g["name"]


def test_principal_point_is_exact():
    """A 0.1 m square's edges, over sub-pixel shifts, centre on the truth (no half-pixel bias)."""
    s = Scene(World("t", TableSpec(), [ObjectSpec("b", "box", (0.1, 0.1, 0.02), (0.385, 0.0, 0.21))]))
    cam = DepthCamera(CameraIntrinsics.from_vfov())
    try:
        centres = []
        for dx in np.linspace(0, 0.00076, 4, endpoint=False):  # ~1 pixel at 0.33 m
            T = np.eye(4)
            T[:3, :3] = np.diag([1, -1, -1])
            T[:3, 3] = [0.385 + dx, dx, 0.55]
            W = to_world(cam.capture(s.client, T), T)
            top = W[np.abs(W[:, 2] - 0.22) < 0.003]
            centres.append([(top[:, 0].min() + top[:, 0].max()) / 2 - 0.385,
                            (top[:, 1].min() + top[:, 1].max()) / 2])
        np.testing.assert_allclose(np.mean(centres, 0), 0.0, atol=1.5e-4)
    finally:
        s.close()


def test_noise_grows_with_depth_squared():
    n = DepthNoise(enabled=True, baseline_m=0.05, sigma_disparity_px=0.08, dropout=0.1)
    rng = np.random.default_rng(0)
    fx = 433.0
    for z in (0.35, 1.0):
        d = n.apply(np.full((200, 200), z), fx, rng)
        ok = np.isfinite(d)
        assert ok.mean() == pytest.approx(0.9, abs=0.01)
        assert d[ok].std() == pytest.approx(z**2 * 0.08 / (fx * 0.05), rel=0.05)
    assert DepthNoise(enabled=False).apply(np.ones((2, 2)), fx, rng).tolist() == [[1, 1], [1, 1]]
