"""graspnet_ros.pictures: top-K score colours, headless PNGs."""

import struct

import numpy as np
import pytest

from graspnet_ros.grasps import GraspArray
from graspnet_ros.pictures import render_grasps_png, score_colors, select_top_k


def png_size(path) -> tuple[int, int]:
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def grasp_row(score, R, t, width=0.05, depth=0.02) -> np.ndarray:
    return np.concatenate([[score, width, 0.02, depth], np.asarray(R).reshape(9), t, [0]])


def test_score_colours_normalised_within_top_k():
    import matplotlib

    cmap = matplotlib.colormaps["coolwarm"]
    rows = np.stack([grasp_row(s, np.eye(3), np.zeros(3)) for s in (0.93, 0.99, 0.95, 0.10)])
    top = select_top_k(rows, 3)
    assert np.allclose(top[:, 0], [0.99, 0.95, 0.93])
    rgba, norm = score_colors(top[:, 0])
    assert np.allclose(norm, [1.0, (0.95 - 0.93) / 0.06, 0.0])  # the 0.10 outside the top-3 is ignored
    assert np.allclose(rgba[0], cmap(1.0)) and np.allclose(rgba[2], cmap(0.0))
    _, flat = score_colors([0.5, 0.5])
    assert np.allclose(flat, 1.0)
    assert score_colors([])[0].shape == (0, 4)


@pytest.fixture
def scene():
    rng = np.random.default_rng(0)
    table = np.column_stack([rng.uniform(0.4, 0.6, 1500), rng.uniform(-0.1, 0.1, 1500), np.full(1500, 0.2)])
    cube = rng.uniform(-0.02, 0.02, (600, 3)) + [0.5, 0.0, 0.22]
    down = np.column_stack([[0, 0, -1], [0, 1, 0], [-1, 0, 0]]).astype(float)
    rows = np.stack([grasp_row(0.2 + 0.1 * i, down, [0.5 + 0.01 * i, 0.0, 0.24]) for i in range(5)])
    return np.concatenate([table, cube]), rows


def test_render_grasps_png_size(tmp_path, scene):
    cloud, rows = scene
    out = render_grasps_png(cloud, GraspArray(rows), tmp_path / "a" / "g.png", title="t", top_k=3,
                            size_px=(640, 320), n_layers=6)
    assert out == str(tmp_path / "a" / "g.png")
    assert png_size(out) == (640, 320)
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (320, 640) and img[..., :3].std() > 0.05  # not a blank canvas


def test_render_without_grasps_and_camera_up(tmp_path, scene):
    cloud, rows = scene
    assert png_size(render_grasps_png(cloud, np.zeros((0, 17)), tmp_path / "e.png", size_px=(400, 200))) == (400, 200)
    assert png_size(render_grasps_png(cloud, rows[0], tmp_path / "c.png", up=(0, -1, 0),
                                      size_px=(400, 200))) == (400, 200)


def test_cli_writes_png(tmp_path, scene):
    import importlib.util
    from pathlib import Path

    cloud, rows = scene
    np.save(tmp_path / "cloud.npy", cloud.astype(np.float32))
    np.save(tmp_path / "grasps.npy", rows)
    script = Path(__file__).resolve().parents[2] / "scripts" / "render_grasps.py"
    spec = importlib.util.spec_from_file_location("render_grasps", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.parse_up("-z") == (0.0, 0.0, -1.0) and mod.parse_up("0,1,0") == (0.0, 1.0, 0.0)
    rc = mod.main(["--cloud", str(tmp_path / "cloud.npy"), "--grasps", str(tmp_path / "grasps.npy"),
                   "--out", str(tmp_path / "o.png"), "--top-k", "2", "--size", "500x250"])
    assert rc == 0 and png_size(tmp_path / "o.png") == (500, 250)
