"""The live view in a real headless Chromium against the real sim and detector."""

import re
import time

import numpy as np
import pytest
from launch_fixtures import wait_log, wait_until
from PIL import Image

from grasp_harness.browser import HeadlessBrowser, chromium_path
from grasp_view.scene import COLOUR_Z_RANGE_M

pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed")]

SIM = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
       "-p", "real_time_factor:=1.0"]
VIEWER = ["-m", "grasp_view.viewer_node", "--ros-args", "-p", "port:=0", "-p", "use_sim_time:=true"]
DETECTOR = ["-m", "graspnet_ros.detector_node", "--ros-args", "--params-file", "config/graspnet_params.yaml",
            "-p", "use_sim_time:=true"]


def colour_share(png, rgb: np.ndarray, tol: int) -> int:
    """Pixels of the screenshot within tol (per channel) of any of the colours rgb (K, 3)."""
    img = np.asarray(Image.open(png).convert("RGB")).reshape(-1, 1, 3).astype(int)
    return int((np.abs(img - rgb[None].astype(int)).max(axis=2) <= tol).any(axis=1).sum())


def table_colours() -> np.ndarray:
    """The height colours of points near the table top (what most of the cloud is)."""
    from matplotlib import colormaps
    lo, hi = COLOUR_Z_RANGE_M
    v = (np.linspace(0.195, 0.215, 5) - lo) / (hi - lo)
    return (255 * colormaps["viridis"](v)[:, :3]).astype(int)


def grasp_pixels(png) -> int:
    """Pixels in the grippers' score colours (pure red to pure blue, no green)."""
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((g < 40) & (r + b > 200) & (np.abs(r + b - 255) < 60)).sum())


def page_text(browser) -> str:
    return browser.evaluate("document.body.innerText") or ""


def test_the_page_shows_the_cloud_and_then_the_detectors_grasps(launch, tmp_path):
    launch("panda_sim", SIM, ready_topic="/joint_states", ready_service="/sim/reset")
    viewer = launch("grasp_viewer", VIEWER)
    url = re.search(r"open (http://\S+)", wait_log(viewer, r"viewer: open http://", 30)).group(1)
    browser = HeadlessBrowser()
    try:
        browser.open(url)
        assert wait_until(lambda: "points drawn" in page_text(browser), 60, 0.5), page_text(browser)
        time.sleep(3.0)      # the robot's meshes and a few clouds reach the canvas
        before = browser.screenshot(tmp_path / "cloud.png")
        cloud_px = colour_share(before, table_colours(), 12)
        assert cloud_px > 5_000, f"{cloud_px} pixels in the table's colours ({before})"
        assert grasp_pixels(before) < 200, before

        launch("detector", DETECTOR, ready_topic="/best_grasp", timeout_s=120.0)
        wait_log(viewer, r"viewer: open", 1)        # still running
        assert wait_until(lambda: grasp_pixels(browser.screenshot(tmp_path / "grasps.png")) > 400, 90, 2.0), \
            f"no gripper drawn ({tmp_path / 'grasps.png'})"
        assert colour_share(tmp_path / "grasps.png", table_colours(), 12) > 5_000
        assert "cloud not placed" not in page_text(browser)
    finally:
        assert browser.stop() == [], "browser processes left behind"
