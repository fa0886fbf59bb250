"""TfListener on a real rclpy node: the probe publishes /tf and /tf_static, the buffer answers."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from geometry_msgs.msg import TransformStamped  # noqa: E402
from launch_fixtures import wait_until  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from ros_common.qos import latched  # noqa: E402
from ros_common.stamps import stamp_from_ns  # noqa: E402
from ros_common.tf_buffer import ExtrapolationError, UnknownFrameError  # noqa: E402
from ros_common.tf_listener import TfListener, tf_qos  # noqa: E402

T0 = 1_000 * 10**9       # a stamp far from zero (zero asks for the latest common time)
MS = 10**6


def transform(parent: str, child: str, xyz, quat_xyzw, stamp_ns: int) -> TransformStamped:
    ts = TransformStamped()
    ts.header.frame_id, ts.child_frame_id = parent, child
    ts.header.stamp = stamp_from_ns(stamp_ns)
    t, r = ts.transform.translation, ts.transform.rotation
    t.x, t.y, t.z = map(float, xyz)
    r.x, r.y, r.z, r.w = map(float, quat_xyzw)
    return ts


YAW_90 = (0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5))


@pytest.fixture
def listener_node(ros):
    """A node of the test process with a TfListener, spun by the probe's executor."""
    import rclpy

    node = rclpy.create_node("tf_listener_test", context=ros.context)
    listener = TfListener(node)
    ros.executor.add_node(node)
    yield node, listener
    ros.executor.remove_node(node)
    node.destroy_node()


@pytest.fixture
def pubs(ros):
    return ros.publisher(TFMessage, "/tf", tf_qos()), ros.publisher(TFMessage, "/tf_static", latched())


def test_static_and_dynamic_links_are_stored_and_interpolated(ros, listener_node, pubs):
    _, listener = listener_node
    tf_pub, static_pub = pubs
    ros.wait_matched(tf_pub)
    ros.wait_matched(static_pub)
    static_pub.publish(TFMessage(transforms=[
        transform("world", "panda_link0", (0, 0, 0), (0, 0, 0, 1), 0),
        transform("/panda_hand", "camera_optical_frame", (0.05, 0, 0.02), YAW_90, 0)]))
    tf_pub.publish(TFMessage(transforms=[
        transform("panda_link0", "panda_hand", (0.4, 0.0, 0.5), (1, 0, 0, 0), T0)]))
    tf_pub.publish(TFMessage(transforms=[
        transform("panda_link0", "panda_hand", (0.6, 0.2, 0.5), (1, 0, 0, 0), T0 + 100 * MS)]))
    assert wait_until(lambda: len(listener.buffer.history("panda_hand")) == 2
                      and "camera_optical_frame" in listener.buffer.static_frames(), 10.0)
    T = listener.lookup("world", "camera_optical_frame", T0 + 50 * MS)
    # hand at (0.5, 0.1, 0.5) turned 180 deg about x: the camera offset (0.05, 0, 0.02) -> (0.05, 0, -0.02)
    np.testing.assert_allclose(T[:3, 3], [0.55, 0.1, 0.48], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-12)
    assert listener.buffer.parent_of("panda_hand") == "panda_link0"     # leading '/' dropped
    assert listener.received["tf"] >= 2 and listener.received["tf_static"] >= 1


def test_a_late_listener_still_gets_the_static_links(ros, pubs):
    import rclpy

    _, static_pub = pubs
    static_pub.publish(TFMessage(transforms=[transform("world", "table", (1, 2, 3), (0, 0, 0, 1), 0)]))
    time.sleep(0.2)
    node = rclpy.create_node("tf_listener_late", context=ros.context)
    listener = TfListener(node)
    ros.executor.add_node(node)
    try:
        assert wait_until(lambda: listener.buffer.can_transform("world", "table", 0), 10.0)
        np.testing.assert_allclose(listener.lookup("world", "table", T0)[:3, 3], [1, 2, 3])
    finally:
        ros.executor.remove_node(node)
        node.destroy_node()


def test_wait_lookup_waits_for_tf_to_reach_the_stamp_and_errors_stay_specific(ros, listener_node, pubs):
    _, listener = listener_node
    tf_pub, _ = pubs
    ros.wait_matched(tf_pub)
    tf_pub.publish(TFMessage(transforms=[transform("base", "arm", (0, 0, 0), (0, 0, 0, 1), T0)]))
    assert wait_until(lambda: listener.buffer.history("arm") == (T0,), 10.0)
    t = time.monotonic()
    with pytest.raises(ExtrapolationError, match=r"'base' -> 'arm' would extrapolate 200\.000 ms into the future"):
        listener.wait_lookup("base", "arm", T0 + 200 * MS, timeout_s=0.3)
    assert 0.25 < time.monotonic() - t < 3.0
    with pytest.raises(UnknownFrameError, match=r"frame 'amr' is unknown \(did you mean 'arm'\?\)"):
        listener.wait_lookup("base", "amr", T0, timeout_s=0.1)
    # a stamp older than the history fails at once: more /tf cannot help it
    t = time.monotonic()
    with pytest.raises(ExtrapolationError, match="into the past"):
        listener.wait_lookup("base", "arm", T0 - 200 * MS, timeout_s=5.0)
    assert time.monotonic() - t < 1.0

    def later() -> None:
        time.sleep(0.3)
        tf_pub.publish(TFMessage(transforms=[transform("base", "arm", (1, 0, 0), (0, 0, 0, 1), T0 + 400 * MS)]))

    threading.Thread(target=later, daemon=True).start()
    T = listener.wait_lookup("base", "arm", T0 + 200 * MS, timeout_s=10.0)
    np.testing.assert_allclose(T[:3, 3], [0.5, 0, 0], atol=1e-12)


def test_a_bad_transform_is_skipped_and_the_rest_of_the_message_kept(ros, listener_node, pubs):
    node, listener = listener_node
    tf_pub, _ = pubs
    ros.wait_matched(tf_pub)
    tf_pub.publish(TFMessage(transforms=[
        transform("base", "broken", (0, 0, 0), (0, 0, 0, 0), T0),          # zero quaternion
        transform("base", "good", (0, 1, 0), (0, 0, 0, 1), T0)]))
    assert wait_until(lambda: listener.buffer.can_transform("base", "good", T0), 10.0)
    assert "broken" not in listener.buffer.frames()
