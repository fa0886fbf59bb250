"""View fusion without ROS: which clouds a ViewMemory keeps, the merge, and the pipeline's use."""

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from graspnet_ros.detector_params import DetectorParams
from graspnet_ros.pipeline import GraspPipeline
from graspnet_ros.view_fusion import View, ViewMemory, same_pose
from panda_description import PandaKinematics, load_robot_config
from ros_common.transforms import transform_points
from tests.graspnet_ros.test_detector_pipeline import FakeDetector

KIN = PandaKinematics()
CONFIG = load_robot_config()
T_OBS = KIN.camera_pose(CONFIG.observation_q)
T_LOOK = KIN.camera_pose(CONFIG.look_around_q[0])


def pose(x=0.0, yaw_deg=0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    T[0, 3] = x
    return T


def view(stamp, T, points) -> View:
    return View(stamp, T, np.asarray(points, np.float32).reshape(-1, 3))


def test_same_pose_tells_a_still_camera_from_a_moving_one():
    assert same_pose(pose(), pose(0.004, 0.5))
    assert not same_pose(pose(), pose(0.006))
    assert not same_pose(pose(), pose(yaw_deg=1.0))


def test_a_view_is_kept_once_the_camera_stands_still_and_the_newest_cloud_of_a_pose_wins():
    mem = ViewMemory(2)
    assert not mem.offer(view(1, pose(), [0, 0, 0]))        # nothing to compare with yet
    assert mem.offer(view(2, pose(), [0, 0, 0.1]))          # still: a view
    assert mem.offer(view(3, pose(0.001), [0, 0, 0.2]))     # still, same pose: replaces it
    assert len(mem) == 1 and mem.views[0].stamp_ns == 3
    assert not mem.offer(view(4, pose(0.1), [1, 0, 0]))     # moving
    assert not mem.offer(view(5, pose(0.2), [2, 0, 0]))     # still moving
    assert mem.offer(view(6, pose(0.2), [2, 0, 0]))         # arrived: a second view
    assert [v.stamp_ns for v in mem.views] == [3, 6]
    mem.offer(view(7, pose(0.4), [3, 0, 0]))
    assert mem.offer(view(8, pose(0.4), [3, 0, 0]))         # a third view: the oldest goes
    assert [v.stamp_ns for v in mem.views] == [6, 8]


def test_the_merge_keeps_one_point_per_voxel_the_newest_views_first():
    mem = ViewMemory(3)
    for stamp, T, pts in [(1, pose(), [[0.001, 0, 0], [0.1, 0, 0]]),
                          (2, pose(), [[0.001, 0, 0], [0.1, 0, 0]]),
                          (3, pose(0.3), [[0.002, 0, 0], [0.2, 0, 0]]),
                          (4, pose(0.3), [[0.002, 0, 0], [0.2, 0, 0]])]:
        mem.offer(view(stamp, T, pts))
    merged = mem.merged(0.005)
    # the shared cell holds the newest view's point; the others come from either view
    assert sorted(map(tuple, np.round(merged, 4))) == [(0.002, 0, 0), (0.1, 0, 0), (0.2, 0, 0)]
    assert len(mem.merged(0.0)) == 4
    assert ViewMemory(2).merged(0.005).shape == (0, 3)


def table_points(rng, n=600) -> np.ndarray:
    """Points on the table top and a box on it, in world."""
    table = np.c_[rng.uniform(0.3, 0.6, n), rng.uniform(-0.15, 0.15, n), np.full(n, 0.2)]
    box = np.c_[rng.uniform(0.44, 0.46, 100), rng.uniform(-0.01, 0.01, 100), rng.uniform(0.2, 0.215, 100)]
    return np.concatenate([table, box])


def test_the_pipeline_detects_on_the_merged_views_in_the_newest_camera_frame():
    rng = np.random.default_rng(0)
    seen_obs, seen_look = table_points(rng), table_points(rng)
    det = FakeDetector()
    pipe = GraspPipeline(DetectorParams(fuse_views=3, voxel_size=0.0), det)
    for stamp, T, world in [(1, T_OBS, seen_obs), (2, T_OBS, seen_obs),
                            (3, T_LOOK, seen_look), (4, T_LOOK, seen_look)]:
        cam = transform_points(world, np.linalg.inv(T)).astype(np.float32)
        res = pipe.process(cam, len(cam), T, T, stamp)
    # the last input: both views, in the look camera's frame
    got = transform_points(det.inputs[-1], T_LOOK)
    want = np.concatenate([seen_look, seen_obs])
    assert len(got) == len(want) and np.allclose(np.sort(got, axis=0), np.sort(want, axis=0), atol=1e-5)
    assert res.counts["views"] == 2 and "2 view(s) merged" in res.diagnostic()
    # the first cloud of each pose came while the camera had not yet stood still: alone
    assert len(det.inputs[0]) == len(seen_obs) and len(det.inputs[2]) == len(seen_look)


def test_changing_fuse_views_forgets_the_views_and_one_view_is_the_cloud_alone():
    rng = np.random.default_rng(1)
    world = table_points(rng)
    cam = transform_points(world, np.linalg.inv(T_OBS)).astype(np.float32)
    det = FakeDetector()
    params = DetectorParams(fuse_views=2)
    pipe = GraspPipeline(params, det)
    pipe.process(cam, len(cam), T_OBS, T_OBS, 1)
    pipe.process(cam, len(cam), T_OBS, T_OBS, 2)
    assert len(pipe.views) == 1
    pipe.use(replace(params, fuse_views=1))
    assert len(pipe.views) == 0
    res = pipe.process(cam, len(cam), T_OBS, T_OBS, 3)
    assert "views" not in res.counts and np.array_equal(det.inputs[-1], cam)
