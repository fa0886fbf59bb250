"""One detection cycle without ROS: frames, crop in world, camera-frame input, top-K, BestGrasp."""

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.detector_params import DetectorParams
from graspnet_ros.grasp_rows import transform_rows
from graspnet_ros.messages import best_grasp_msg
from graspnet_ros.pipeline import GraspPipeline, UnknownFrame, cloud_frame_pose, no_grasp_reason
from graspnet_ros.pointcloud import crop_box_mask
from graspnet_ros.support_plane import heights_above
from graspnet_ros.weights import REPO_ROOT, resolve_checkpoint
from panda_description import PandaKinematics, load_robot_config
from ros_common.transforms import transform_points

KIN = PandaKinematics()
Q_OBS = load_robot_config().observation_q
T_WC = KIN.camera_pose(Q_OBS)


def row(score, R, t, width=0.05, depth=0.02):
    return np.concatenate([[score, width, 0.02, depth], np.asarray(R).reshape(9), t, [-1]])


@dataclass
class FakeConfig:
    top_k: int = 10
    min_object_height: float = 0.01


class FakeDetector:
    """Records its input; proposes a grasp at each of the first points and returns the
    config's top_k of them, best first (as GraspDetector does)."""

    def __init__(self, n=15):
        self.n, self.inputs, self.planes, self.config = n, [], [], FakeConfig()

    def detect(self, cloud, support_plane=None):
        self.inputs.append(np.array(cloud))
        self.planes.append(support_plane)
        pts = cloud[: self.n]
        scores = np.random.default_rng(0).permutation(len(pts)) / 10.0
        grasps = np.array([row(s, np.eye(3), p) for s, p in zip(scores, pts)]).reshape(-1, 17)
        grasps = grasps[np.argsort(-grasps[:, 0], kind="stable")][: self.config.top_k]
        return SimpleNamespace(grasps=grasps, counts={"decoded": len(grasps)},
                               timings_ms={"network": 1.0})


def scene_in_camera_frame():
    rng = np.random.default_rng(1)
    inside = rng.uniform([0.2, -0.2, 0.2], [0.6, 0.2, 0.3], size=(400, 3))
    outside = rng.uniform([0.2, -0.2, 0.0], [0.6, 0.2, 0.15], size=(300, 3))   # below z_min
    world = np.concatenate([inside, outside])
    return transform_points(world, np.linalg.inv(T_WC)), world


def test_crop_happens_in_world_and_the_detector_sees_camera_frame():
    params = DetectorParams(top_k=10)
    det = FakeDetector()
    cam, world = scene_in_camera_frame()
    res = GraspPipeline(params, det).process(cam, len(cam), T_WC, T_WC)
    assert res.ok and res.counts == {"in": 700, "finite": 700, "out_of_range": 0, "zero": 0,
                                 "cropped": 400}
    fed = det.inputs[0]
    np.testing.assert_allclose(fed, cam[:400], atol=1e-6)         # camera frame, in the box
    assert crop_box_mask(transform_points(fed, T_WC), params.crop_lower, params.crop_upper).all()
    # top-K, score-descending, in world, inside the crop box
    assert len(res.grasps) == 10 and np.all(np.diff(res.grasps[:, 0]) <= 0)
    assert crop_box_mask(res.grasps[:, 13:16], params.crop_lower, params.crop_upper).all()
    np.testing.assert_allclose(res.grasps[:, 4:13].reshape(-1, 3, 3)[0], T_WC[:3, :3])
    assert "points in 700 (finite 700) -> crop 400" in res.diagnostic()
    # the support plane reaches the detector in the camera frame: world height - support_z
    heights = heights_above(fed, det.planes[0])
    np.testing.assert_allclose(heights, transform_points(fed, T_WC)[:, 2] - params.support_z, atol=1e-6)


def test_live_parameters_reach_the_detector_and_the_crop():
    det = FakeDetector()
    cam, _ = scene_in_camera_frame()
    pipe = GraspPipeline(DetectorParams(), det)
    assert len(pipe.process(cam, len(cam), T_WC, T_WC).grasps) == 10
    pipe.use(DetectorParams(top_k=3, min_object_height=0.02, crop_z_max=0.25))
    assert det.config == FakeConfig(top_k=3, min_object_height=0.02)
    res = pipe.process(cam, len(cam), T_WC, T_WC)
    assert len(res.grasps) == 3 and res.counts["cropped"] < 400


def test_a_world_frame_cloud_is_cropped_without_moving_it():
    det = FakeDetector()
    cam, world = scene_in_camera_frame()
    res = GraspPipeline(DetectorParams(), det).process(world.astype(np.float32), 700,
                                                       np.eye(4), T_WC)
    np.testing.assert_allclose(det.inputs[0], cam[:400], atol=1e-5)
    assert res.counts["cropped"] == 400


@pytest.mark.parametrize("points, n_in, key", [
    (np.empty((0, 3), np.float32), 0, "empty"),
    (np.empty((0, 3), np.float32), 50, "no_finite"),
    (np.array([[0.3, 0.0, 1.0]], np.float32), 1, "crop"),     # above the box, near the camera
])
def test_reasons_for_no_grasp(points, n_in, key):
    det = FakeDetector()
    res = GraspPipeline(DetectorParams(), det).process(points, n_in, np.eye(4), T_WC)
    assert not res.ok and res.reason_key == key and res.reason and det.inputs == []


def test_detector_without_grasps_gives_a_reason():
    det = FakeDetector(n=0)
    cam, _ = scene_in_camera_frame()
    res = GraspPipeline(DetectorParams(), det).process(cam, len(cam), T_WC, T_WC)
    assert not res.ok and res.reason_key == "no_grasp" and "no grasp" in res.reason


def test_no_grasp_reason_names_the_stage_where_the_grasps_ran_out():
    none_seen = no_grasp_reason(900, {"decoded": 0}, 0.312)
    assert "none of its seed points for an object" in none_seen and "31%" in none_seen
    collide = no_grasp_reason(900, {"decoded": 40, "collision_free": 0}, 0.9)
    assert "collides with the cloud (the open Panda hand" in collide and "'panda'" in collide
    assert "thin fingers" in no_grasp_reason(900, {"decoded": 40, "collision_free": 0}, 0.9, "graspnet")
    assert no_grasp_reason(900, {"decoded": 0}, None).endswith("after NMS 0)")
    with_prior = no_grasp_reason(900, {"decoded": 0}, 0.3, "panda", 0.01, 0.2)
    assert "no seed stands more than 0.01 m above the support plane z = 0.2 m" in with_prior


def test_grasp_rows_to_world():
    R = Rotation.random(random_state=3).as_matrix()
    t = np.array([0.01, -0.02, 0.3])
    out = transform_rows(row(0.5, R, t)[None], T_WC)[0]
    np.testing.assert_allclose(out[4:13].reshape(3, 3), T_WC[:3, :3] @ R, atol=1e-12)
    np.testing.assert_allclose(out[13:16], T_WC[:3, :3] @ t + T_WC[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(out[[0, 1, 2, 3, 16]], [0.5, 0.05, 0.02, 0.02, -1])


def test_best_grasp_message_comes_from_one_array():
    from builtin_interfaces.msg import Time
    rows = np.array([row(0.9 - 0.1 * i, Rotation.random(random_state=i).as_matrix(),
                         [0.4, 0.01 * i, 0.25], width=0.03 + 0.001 * i, depth=0.01 * (i % 4 + 1))
                     for i in range(5)])
    msg = best_grasp_msg(rows, Time(sec=12, nanosec=34))
    assert msg.pose.header.frame_id == "world"
    assert (msg.pose.header.stamp.sec, msg.pose.header.stamp.nanosec) == (12, 34)
    assert len(msg.candidates) == 5 and msg.candidates[0].pose == msg.pose.pose
    top = msg.candidates[0]
    assert (msg.width, msg.depth, msg.score) == (top.width, top.depth, top.score)
    for c, r in zip(msg.candidates, rows):
        q = c.pose.orientation
        R = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        np.testing.assert_allclose(R, r[4:13].reshape(3, 3), atol=1e-6)
        assert (c.pose.position.x, c.pose.position.y, c.pose.position.z) == tuple(r[13:16])
        assert c.score == pytest.approx(r[0]) and c.width == pytest.approx(r[1])


def test_frames():
    np.testing.assert_allclose(cloud_frame_pose("camera_optical_frame", Q_OBS, KIN), T_WC)
    np.testing.assert_array_equal(cloud_frame_pose("/world", Q_OBS, KIN), np.eye(4))
    np.testing.assert_allclose(cloud_frame_pose("panda_hand", Q_OBS, KIN), KIN.fk(Q_OBS))
    with pytest.raises(UnknownFrame, match="mystery"):
        cloud_frame_pose("mystery", Q_OBS, KIN)


def test_resolve_checkpoint(tmp_path, monkeypatch):
    f = tmp_path / "w.tar"
    f.write_bytes(b"x")
    assert resolve_checkpoint(str(f))[0] == f
    monkeypatch.chdir(tmp_path)
    assert resolve_checkpoint("w.tar")[0] == f
    found, tried = resolve_checkpoint("models/none.tar")
    assert found is None and tried == [tmp_path / "models/none.tar",
                                       REPO_ROOT / "models/none.tar"]
