"""The live view in a real headless Chromium against the real sim and detector."""

import re

import numpy as np
import pytest
from launch_fixtures import wait_log, wait_until
from PIL import Image

from grasp_harness.browser import HeadlessBrowser, chromium_path

pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed")]

SIM = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
       "-p", "real_time_factor:=1.0"]
VIEWER = ["-m", "grasp_view.viewer_node", "--ros-args", "-p", "port:=0", "-p", "use_sim_time:=true"]
DETECTOR = ["-m", "graspnet_ros.detector_node", "--ros-args", "--params-file", "config/graspnet_params.yaml",
            "-p", "use_sim_time:=true"]


def saturated_pixels(png) -> int:
    """Pixels of clear colour: the cloud's height colours and the grippers. The page's
    background, grid, robot and text are white, grey or black."""
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    return int((img.max(axis=2) - img.min(axis=2) > 60).sum())


def grasp_pixels(png) -> int:
    """Pixels in the grippers' score colours, (v, 0, 1 - v) * 255: pure red to pure blue. The
    cloud's colours (viridis) all have more green, or less red + blue."""
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((g < 40) & (np.abs(r + b - 255) < 35)).sum())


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
        before = tmp_path / "cloud.png"
        # the canvas shows the cloud once the page has drawn it (seconds on a loaded machine)
        assert wait_until(lambda: saturated_pixels(browser.screenshot(before)) > 5_000, 60, 1.0), \
            f"{saturated_pixels(before)} pixels in the cloud's colours ({before})"
        cloud_only = grasp_pixels(before)
        assert cloud_only < 200, before

        launch("detector", DETECTOR, ready_topic="/best_grasp", timeout_s=120.0)
        wait_log(viewer, r"viewer: open", 1)        # still running
        # Ten thin grippers on the objects, partly inside their points: in the page's default
        # view about 300 pixels of their colours beyond what the cloud alone has.
        grasps = tmp_path / "grasps.png"
        assert wait_until(lambda: grasp_pixels(browser.screenshot(grasps)) > cloud_only + 200, 120, 2.0), \
            f"no gripper drawn: {grasp_pixels(grasps)} pixels in their colours, {cloud_only} before ({grasps})"
        assert saturated_pixels(grasps) > 5_000
        assert "cloud not placed" not in page_text(browser)
    finally:
        assert browser.stop() == [], "browser processes left behind"
