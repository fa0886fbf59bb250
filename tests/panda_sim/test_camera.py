"""Depth camera geometry: intrinsics, FK-derived view, back-projection, noise (no ROS)."""

import numpy as np
import pybullet as p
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


def test_the_floor_is_drawn_around_the_table_and_still_collides(setup):
    """The collision plane is hidden from the renderer and slabs draw the floor around the
    table (Scene._draw_floor_around): a view past the table's edge sees the floor at z = 0
    everywhere beside the table, and an object dropped beside the table lands on it."""
    s, kin, cfg = setup
    cam = DepthCamera(CameraIntrinsics.from_vfov())
    q = s.joint_state()[0][:7].copy()
    q[0] += 0.6                                  # turned to look past the table's side
    T = kin.camera_pose(q)
    depth = cam.render_depth(s.client, T)
    assert np.isfinite(depth).all()              # no pixel sees through the floor
    W = to_world(cam.capture(s.client, T), T)
    (x0, x1), (y0, y1) = s.table.x_range, s.table.y_range
    off_table = ~((W[:, 0] > x0 - 0.01) & (W[:, 0] < x1 + 0.01)
                  & (W[:, 1] > y0 - 0.01) & (W[:, 1] < y1 + 0.01))
    off_table &= np.hypot(W[:, 0], W[:, 1]) > 0.3          # the robot's base aside
    assert off_table.sum() > 20_000
    assert np.abs(W[off_table, 2]).max() < 1e-4  # all on the floor's top face
    assert W[:, 2].min() > -1e-4
    body = s.add_object(ObjectSpec(name="beside_table", shape="box", size=(0.04, 0.04, 0.04),
                                   position=(x0 - 0.2, 0.0, 0.3))).body
    try:
        for _ in range(480):
            s.step()
        z = p.getBasePositionAndOrientation(body, physicsClientId=s.client)[0][2]
        assert z == pytest.approx(0.02, abs=0.002)
    finally:
        s.remove_object("beside_table")
