"""The look-around poses of config/robot.yaml: valid, and each one a view of the table."""

import numpy as np
import pytest

from panda_description import ARM_LIMITS, PandaKinematics, load_robot_config

TABLE_Z_M = 0.20


@pytest.fixture(scope="module")
def kin():
    return PandaKinematics()


def test_look_around_poses_are_listed_within_the_joint_limits():
    looks = load_robot_config().look_around_q
    assert looks.shape == (3, 7)
    assert np.all(looks >= ARM_LIMITS.q_min) and np.all(looks <= ARM_LIMITS.q_max)


def test_each_look_around_pose_sees_the_workspace_from_elsewhere(kin):
    """The camera looks down within 30 deg of vertical from 0.2-0.45 m above the table, its
    axis meets the table within 15 cm of the observation view's centre, and no two views
    share a camera position."""
    def view(q):
        T = kin.camera_pose(q)
        origin, axis = T[:3, 3], T[:3, 2]
        hit = origin + (TABLE_Z_M - origin[2]) / axis[2] * axis
        return origin, axis, hit

    _, _, centre = view(kin.config.observation_q)
    origins = [view(kin.config.observation_q)[0]]
    for q in kin.config.look_around_q:
        origin, axis, hit = view(q)
        assert axis[2] < -np.cos(np.radians(30)), axis
        assert 0.2 <= origin[2] - TABLE_Z_M <= 0.45, origin
        assert np.linalg.norm(hit[:2] - centre[:2]) <= 0.15, hit
        assert min(np.linalg.norm(origin - o) for o in origins) >= 0.05, origin
        origins.append(origin)


def test_a_bad_look_around_list_is_refused(tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text("camera_mount: {xyz: [0, 0, 0], rpy: [0, 0, 0]}\n"
                   "observation_q: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]\n"
                   "look_around_q: [[0, 1, 2]]\n")
    with pytest.raises(ValueError, match="look_around_q"):
        load_robot_config(bad)
    bad.write_text("camera_mount: {xyz: [0, 0, 0], rpy: [0, 0, 0]}\n"
                   "observation_q: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]\n")
    assert load_robot_config(bad).look_around_q.shape == (0, 7)  # optional
