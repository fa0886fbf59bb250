"""panda_description.urdf: the published URDF parses, resolves its meshes, and matches the executor's model."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pinocchio as pin
import pytest

from panda_description import CAMERA_FRAME, HAND_FRAME, WORLD_FRAME, PandaKinematics, load_robot_config
from panda_description.config import RobotConfig, pose_from_xyz_rpy
from panda_description.urdf import (
    CAMERA_LINK,
    OPTICAL_RPY,
    camera_link_pose,
    origin_matrix,
    robot_description,
    rotation_from_rpy,
    rpy_from_rotation,
)


@pytest.fixture(scope="module")
def kin():
    return PandaKinematics()


@pytest.fixture(scope="module")
def urdf():
    return robot_description()


@pytest.fixture(scope="module")
def model(urdf):
    return pin.buildModelFromXML(urdf)


def body_frames(model) -> list[str]:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]


def fixed_joint(urdf: str, child: str) -> ET.Element:
    root = ET.fromstring(urdf)
    return next(j for j in root.findall("joint") if j.find("child").get("link") == child)


def random_qs(model, n=20, seed=0):
    np.random.seed(seed)   # pinocchio's randomConfiguration draws from numpy's global state
    return [pin.randomConfiguration(model) for _ in range(n)]


def test_same_joints_and_every_link_with_the_same_fk(model, kin):
    assert model.nq == kin.model.nq == 9
    assert list(model.names) == list(kin.model.names)
    links = body_frames(kin.model)
    assert set(links) | {WORLD_FRAME, CAMERA_LINK, CAMERA_FRAME} == set(body_frames(model))
    data = model.createData()
    for q in random_qs(model):
        pin.framesForwardKinematics(model, data, q)
        for name in links:
            T = data.oMf[model.getFrameId(name)].homogeneous
            np.testing.assert_allclose(T, kin.fk(q, name), atol=1e-12, err_msg=name)
        assert np.allclose(data.oMf[model.getFrameId(WORLD_FRAME)].homogeneous, np.eye(4), atol=0)


def test_camera_optical_frame_is_exactly_the_mount(model, kin):
    data = model.createData()
    for q in random_qs(model, seed=1):
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[model.getFrameId(CAMERA_FRAME)].homogeneous
        np.testing.assert_allclose(T, kin.camera_pose(q), atol=1e-9)
        hand = data.oMf[model.getFrameId(HAND_FRAME)].homogeneous
        np.testing.assert_allclose(np.linalg.inv(hand) @ T, kin.config.camera_mount, atol=1e-12)


def test_camera_link_follows_the_body_convention_at_the_mount(model, urdf):
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    link = data.oMf[model.getFrameId(CAMERA_LINK)].homogeneous
    optical = data.oMf[model.getFrameId(CAMERA_FRAME)].homogeneous
    R = link[:3, :3].T @ optical[:3, :3]          # optical axes in camera_link
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)    # optical z (forward) = body x
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)   # optical x (right) = -body y (left)
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)   # optical y (down) = -body z (up)
    np.testing.assert_allclose(link[:3, 3], optical[:3, 3], atol=0)   # one origin
    o = fixed_joint(urdf, CAMERA_FRAME)
    assert o.find("parent").get("link") == CAMERA_LINK and o.get("type") == "fixed"
    assert [float(v) for v in o.find("origin").get("xyz").split()] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose([float(v) for v in o.find("origin").get("rpy").split()], OPTICAL_RPY, atol=1e-15)
    c = fixed_joint(urdf, CAMERA_LINK)
    assert c.find("parent").get("link") == HAND_FRAME and c.get("type") == "fixed"


def test_world_is_the_root_with_panda_link0_at_identity(urdf):
    root = ET.fromstring(urdf)
    children = {j.find("child").get("link") for j in root.findall("joint")}
    assert [link.get("name") for link in root.findall("link") if link.get("name") not in children] == [WORLD_FRAME]
    j = fixed_joint(urdf, "panda_link0")
    assert j.find("parent").get("link") == WORLD_FRAME and j.get("type") == "fixed"
    assert [float(v) for v in j.find("origin").get("xyz").split() + j.find("origin").get("rpy").split()] == [0.0] * 6


def test_meshes_are_absolute_file_uris_that_exist(urdf):
    names = [m.get("filename") for m in ET.fromstring(urdf).iter("mesh")]
    assert len(names) >= 11
    for name in names:
        uri = urlparse(name)
        assert uri.scheme == "file" and Path(unquote(uri.path)).is_absolute(), name
        assert Path(unquote(uri.path)).is_file(), name


def test_pinocchio_loads_the_meshes_from_the_text(model, urdf, kin):
    geom = pin.buildGeomFromUrdfString(model, urdf, pin.COLLISION)
    assert geom.ngeoms == kin.collision_model.ngeoms
    assert all(Path(g.meshPath).is_file() for g in geom.geometryObjects)


def test_pybullet_loads_the_text(tmp_path, urdf):
    # The world root and the camera links are fine for pybullet too (the sim still loads
    # panda.urdf: pybullet would weigh the inertia-less camera links 1 kg each).
    import pybullet as p
    path = tmp_path / "panda.urdf"
    path.write_text(urdf)
    c = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(path), useFixedBase=True, physicsClientId=c)
        n = p.getNumJoints(body, physicsClientId=c)
        joints = {p.getJointInfo(body, j, physicsClientId=c)[1].decode() for j in range(n)}
        assert {"world_joint", "camera_link_joint", "camera_optical_frame_joint", "panda_joint1"} <= joints
    finally:
        p.disconnect(c)


def test_another_mount_composes_exactly():
    base = load_robot_config()
    for xyz, rpy in [((0.05, -0.02, 0.03), (0.1, -0.2, 0.3)), ((0.0, 0.0, 0.1), (0.0, math.pi / 2, 0.0)),
                     ((0.1, 0.0, 0.0), (math.pi, 0.0, -math.pi / 2))]:
        mount = pose_from_xyz_rpy(xyz, rpy)
        model = pin.buildModelFromXML(robot_description(RobotConfig(mount, base.observation_q, base.look_around_q)))
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        hand = data.oMf[model.getFrameId(HAND_FRAME)].homogeneous
        cam = data.oMf[model.getFrameId(CAMERA_FRAME)].homogeneous
        np.testing.assert_allclose(np.linalg.inv(hand) @ cam, mount, atol=1e-12)
        np.testing.assert_allclose(camera_link_pose(mount) @ origin_matrix((0, 0, 0), OPTICAL_RPY), mount, atol=1e-15)


def test_rpy_round_trip_including_gimbal_lock():
    rng = np.random.default_rng(3)
    cases = [rng.uniform([-math.pi, -math.pi / 2, -math.pi], [math.pi, math.pi / 2, math.pi]) for _ in range(200)]
    cases += [(0.3, math.pi / 2, 0.2), (-1.0, -math.pi / 2, 0.5), (0.0, 0.0, 0.0)]
    for rpy in cases:
        R = rotation_from_rpy(rpy)
        np.testing.assert_allclose(rotation_from_rpy(rpy_from_rotation(R)), R, atol=1e-12)


def test_existing_camera_link_is_refused(tmp_path):
    from panda_description.robot import URDF_PATH
    text = URDF_PATH.read_text().replace("</robot>", '<link name="camera_link"/></robot>')
    path = tmp_path / "with_camera.urdf"
    path.write_text(text)
    with pytest.raises(ValueError, match="camera_link"):
        robot_description(urdf=path)
