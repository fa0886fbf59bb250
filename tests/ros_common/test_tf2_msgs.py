"""tf2_msgs/msg/TFMessage from msg_defs/tf2_msgs matches upstream Jazzy's, so real tf2 and
RViz read our /tf and /tf_static."""

import ctypes
import json
import sys
from pathlib import Path

from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

# The hash upstream ROS 2 Jazzy's tf2_msgs advertises for this type (REP-2011, RIHS01).
UPSTREAM_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
PREFIX = Path(sys.prefix)  # setup.sh installs the package into the venv prefix


class _TypeHash(ctypes.Structure):  # rosidl_type_hash_t
    _fields_ = [("version", ctypes.c_uint8), ("value", ctypes.c_uint8 * 32)]


def test_single_field_transforms():
    assert TFMessage.get_fields_and_field_types() == {
        "transforms": "sequence<geometry_msgs/TransformStamped>"}
    assert TFMessage().transforms == []


def test_type_hash_in_installed_type_description_is_upstreams():
    desc = json.loads((PREFIX / "share/tf2_msgs/msg/TFMessage.json").read_text())
    own = [h for h in desc["type_hashes"] if h["type_name"] == "tf2_msgs/msg/TFMessage"]
    assert [h["hash_string"] for h in own] == [UPSTREAM_HASH]


def test_compiled_type_hash_is_upstreams():
    # The hash the type support hands the RMW, i.e. what goes out on the graph.
    lib = ctypes.CDLL(str(PREFIX / "lib/libtf2_msgs__rosidl_generator_c.so"))
    get_hash = lib.tf2_msgs__msg__TFMessage__get_type_hash
    get_hash.argtypes = [ctypes.c_void_p]
    get_hash.restype = ctypes.POINTER(_TypeHash)
    h = get_hash(None).contents
    assert f"RIHS{h.version:02}_{bytes(h.value).hex()}" == UPSTREAM_HASH


def _transform(parent: str, child: str, sec: int, xyz, quat_xyzw):
    from geometry_msgs.msg import TransformStamped
    t = TransformStamped()
    t.header.frame_id = parent
    t.header.stamp.sec, t.header.stamp.nanosec = sec, 250_000_000
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
     t.transform.rotation.w) = quat_xyzw
    return t


def test_two_transforms_round_trip_through_cdr():
    msg = TFMessage(transforms=[
        _transform("world", "panda_link0", 12, (0.1, -0.2, 0.3), (0.0, 0.0, 0.0, 1.0)),
        _transform("panda_hand", "camera_link", 13, (0.05, 0.0, 0.04),
                   (0.5, -0.5, 0.5, -0.5)),
    ])
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, TFMessage)
    assert back == msg
    assert [t.child_frame_id for t in back.transforms] == ["panda_link0", "camera_link"]
    assert back.transforms[1].transform.rotation.w == -0.5
