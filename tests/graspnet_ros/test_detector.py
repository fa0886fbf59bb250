"""GraspDetector pipeline: refusal of random weights, degenerate inputs, determinism."""

import numpy as np
import pytest
import torch

from graspnet_ros.grasp_detector import (
    DetectorConfig,
    GraspDetector,
    RandomWeightsRefused,
    finite_points,
    resample,
)
from graspnet_ros.model.checkpoint import save_checkpoint
from graspnet_ros.offline_test import main as offline_main
from graspnet_ros.offline_test import synthetic_cube_cloud

SMALL = dict(num_point=2100, device="cpu", seed=3, allow_random_weights=True)


@pytest.fixture(scope="module")
def detector():
    return GraspDetector(DetectorConfig(**SMALL))


@pytest.fixture(scope="module")
def cloud():
    return synthetic_cube_cloud(0, n_table=6000, n_cube=3000)


def test_refuses_random_weights_without_opt_in():
    with pytest.raises(RandomWeightsRefused, match="random weights"):
        GraspDetector(DetectorConfig(device="cpu"))


def test_fewer_than_64_points_gives_empty(detector):
    res = detector.detect(np.random.default_rng(0).uniform(size=(63, 3)))
    assert len(res.grasps) == 0 and res.counts["finite"] == 63 and res.max_object_prob is None
    nan_only = np.full((500, 3), np.nan)
    assert len(detector.detect(nan_only).grasps) == 0


def test_nan_inf_dropped_and_output_finite(detector, cloud):
    dirty = cloud.copy()
    dirty[::7, 0] = np.nan
    dirty[::11, 2] = np.inf
    dirty[::13, 1] = -np.inf
    res = detector.detect(dirty)
    assert res.counts["finite"] == len(finite_points(dirty)) < len(dirty)
    arr = res.grasps.to_array()
    assert np.isfinite(arr).all()
    assert len(res.grasps) <= 10  # random weights: everything may collide
    assert np.all(np.diff(res.grasps.scores) <= 0)
    c = res.counts
    assert c["decoded"] >= c["collision_free"] >= c["after_nms"] >= c["output"]
    for k in ("prepare", "network", "decode", "collision", "nms", "total"):
        assert k in res.timings_ms
    assert "collision-free" in res.summary()
    assert 0.0 <= res.max_object_prob <= 1.0


def test_support_plane_prior_decodes_the_seeds_above_the_table(cloud):
    # a network whose objectness calls every seed background: only the prior can add seeds
    det = GraspDetector(DetectorConfig(**SMALL, min_object_height=0.01))
    with torch.no_grad():
        det.net.view_estimator.vpmodule.conv3.bias[:2] = torch.tensor([100.0, -100.0])
    # synthetic_cube_cloud: the camera looks along +z at a table 0.55 m away and a 5 cm cube,
    # so "up" is -z and a point's height above the table is 0.55 - z
    table = np.array([0.0, 0.0, -1.0, 0.55])
    assert det.detect(cloud, raw=True).counts["decoded"] == 0
    prior = det.detect(cloud, raw=True, support_plane=table)
    assert prior.counts["decoded"] == prior.counts["height_seeds"] > 0
    heights = 0.55 - prior.grasps.to_array()[:, 15]
    assert np.all(heights > det.config.min_object_height)   # seeds on the cube, none on the table
    # a plane above every point adds nothing; min_object_height 0 turns the prior off
    assert det.detect(cloud, raw=True, support_plane=np.array([0.0, 0.0, -1.0, 0.0])).counts["decoded"] == 0
    det.config.min_object_height = 0.0
    assert det.detect(cloud, raw=True, support_plane=table).counts["decoded"] == 0


def test_deterministic_for_a_seed(detector, cloud):
    a = detector.detect(cloud).grasps.to_array()
    b = detector.detect(cloud).grasps.to_array()
    np.testing.assert_array_equal(a, b)
    other = GraspDetector(DetectorConfig(**SMALL))
    np.testing.assert_array_equal(other.detect(cloud).grasps.to_array(), a)


def test_raw_mode_keeps_decode_rows(detector):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.1, 0.1, (2100, 3)).astype(np.float32)
    pts[:, 2] += 0.5
    res = detector.detect(pts, raw=True)
    assert res.counts["sampled"] == 2100 and res.counts["decoded"] == len(res.grasps)


def test_resample_pads_by_duplicates_never_zeros():
    rng = np.random.default_rng(0)
    pts = rng.uniform(1, 2, (100, 3)).astype(np.float32)
    out = resample(pts, 250, rng)
    assert out.shape == (250, 3) and (out >= 1).all()
    assert {tuple(r) for r in out} == {tuple(r) for r in pts}  # every point kept, then duplicates
    sub = resample(pts, 40, rng)
    assert len({tuple(r) for r in sub}) == 40


def test_offline_test_uses_the_shipped_weights_by_default(capsys):
    assert offline_main(["--num-point", "2100", "--device", "cpu"]) == 0
    text = capsys.readouterr().out
    assert "graspnet_panda.tar" in text and "RANDOM WEIGHTS" not in text


def test_offline_test_refuses_a_missing_checkpoint(tmp_path, capsys):
    assert offline_main(["--checkpoint", str(tmp_path / "none.tar"), "--device", "cpu"]) == 2
    assert "none.tar" in capsys.readouterr().err


def test_offline_test_cli(tmp_path, detector, capsys):
    ck = tmp_path / "ck.tar"
    save_checkpoint(detector.net, ck)
    out = tmp_path / "g.npy"
    cloud = tmp_path / "c.npy"
    np.save(cloud, synthetic_cube_cloud(1, n_table=4000, n_cube=2000))
    assert offline_main(["--checkpoint", str(ck), "--cloud", str(cloud), "--num-point", "2100", "--device", "cpu",
                         "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "162 tensors" in text and "top-3 scores" in text and "after NMS" in text
    assert np.load(out).shape[1] == 17


def test_resampling_shuffles_the_point_order():
    """A small cloud padded to num_point keeps every point but not its input order (the
    queries take hits in index order, so a raster-ordered cloud biases every neighbourhood)."""
    from graspnet_ros.grasp_detector import resample_indices

    idx = resample_indices(1000, 1500, np.random.default_rng(0))
    assert idx.shape == (1500,) and set(idx.tolist()) == set(range(1000))
    assert not np.array_equal(idx[:1000], np.arange(1000))
    big = resample_indices(3000, 1500, np.random.default_rng(0))
    assert len(set(big.tolist())) == 1500
