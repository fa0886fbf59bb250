"""The ROS-free TF buffer: interpolation, extrapolation limits, tree walks, history, errors, threads."""

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ros_common.tf_buffer import (
    NS_PER_S,
    ExtrapolationError,
    NotConnectedError,
    TfBuffer,
    TransformError,
    UnknownFrameError,
    matrix_from_tq,
    tq_from_matrix,
)
from ros_common.transforms import invert_transform

RNG = np.random.default_rng(11)
S = NS_PER_S
ARM = ["world", "panda_link0", "panda_link1", "panda_link2", "panda_link3", "panda_link4",
       "panda_link5", "panda_link6", "panda_link7", "panda_hand"]
CAMERA = ["panda_hand", "camera_link", "camera_optical_frame"]


def random_pose(scale: float = 0.5) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=RNG.integers(1 << 31)).as_matrix()
    T[:3, 3] = RNG.uniform(-scale, scale, 3)
    return T


def arm_buffer(stamps_ns: list[int]) -> tuple[TfBuffer, dict[str, dict[int, np.ndarray]]]:
    """9-link arm (world->link0 and link7->hand static, the joints dynamic) plus a static camera mount."""
    buf, truth = TfBuffer(), {}
    for parent, child in zip(ARM[:-1], ARM[1:]):
        static = child in ("panda_link0", "panda_hand")
        if static:
            T = random_pose()
            buf.set_transform(parent, child, T, 0, static=True)
            truth[child] = {t: T for t in stamps_ns}
        else:
            truth[child] = {t: random_pose() for t in stamps_ns}
            for t, T in truth[child].items():
                buf.set_transform(parent, child, T, t)
    for parent, child in zip(CAMERA[:-1], CAMERA[1:]):
        T = random_pose(0.1)
        buf.set_transform(parent, child, T, 0, static=True)
        truth[child] = {t: T for t in stamps_ns}
    return buf, truth


def product(chain: list[str], truth: dict, t: int) -> np.ndarray:
    """T_chain[0]_chain[-1] as the plain product of the links from the top down."""
    T = np.eye(4)
    for child in chain[1:]:
        T = T @ truth[child][t]
    return T


def test_exact_stamp_returns_the_sample_bit_for_bit():
    buf, T0, T1 = TfBuffer(), random_pose(), random_pose()
    buf.set_transform("a", "b", T0, 5 * S)
    buf.set_transform("a", "b", T1, 6 * S)
    out = buf.lookup("a", "b", 6 * S)
    assert np.array_equal(out, T1)
    out[0, 0] = 99.0  # a fresh array: scribbling on it must not reach the buffer
    assert np.array_equal(buf.lookup("a", "b", 6 * S), T1)
    assert np.array_equal(buf.lookup("a", "b", 5 * S), T0)


def test_interpolation_halfway_matches_an_independent_slerp():
    buf, T0, T1 = TfBuffer(), random_pose(), random_pose()
    buf.set_transform("a", "b", T0, 10 * S)
    buf.set_transform("a", "b", T1, 12 * S)
    for frac in (0.5, 0.25, 0.9):
        t = 10 * S + round(frac * 2 * S)
        out = buf.lookup("a", "b", t)
        np.testing.assert_allclose(out[:3, 3], (1 - frac) * T0[:3, 3] + frac * T1[:3, 3], atol=1e-12)
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))
        np.testing.assert_allclose(out[:3, :3], slerp([frac]).as_matrix()[0], atol=1e-10)
        np.testing.assert_allclose(out[:3, :3].T @ out[:3, :3], np.eye(3), atol=1e-12)


def test_slerp_takes_the_short_way_and_handles_equal_rotations():
    buf = TfBuffer()
    buf.set_transform_tq("a", "b", [0, 0, 0], [0, 0, np.sin(0.1), np.cos(0.1)], 0)
    buf.set_transform_tq("a", "b", [0, 0, 0], [0, 0, -np.sin(0.3), -np.cos(0.3)], 2 * S)  # the same as +q
    yaw = Rotation.from_matrix(buf.lookup("a", "b", S)[:3, :3]).as_euler("xyz")[2]
    assert yaw == pytest.approx(0.4, abs=1e-12)  # halfway between 0.2 and 0.6 rad, not round the long way
    buf.set_transform("c", "d", np.eye(4), 0)
    buf.set_transform("c", "d", np.eye(4), S)
    np.testing.assert_allclose(buf.lookup("c", "d", S // 3), np.eye(4), atol=1e-15)


@pytest.mark.parametrize("rotvec", [[0.1, -0.2, 0.05], [3.1, 0.1, -0.05], [0.1, 3.1, 0.05], [-0.05, 0.1, 3.1],
                                    [np.pi, 0, 0], [0, 0, -np.pi]])
def test_interpolating_between_two_rotations_near_half_a_turn(rotvec):
    # Near identity and near 180 deg about each axis: every branch of the matrix -> quaternion step.
    R0 = Rotation.from_rotvec(rotvec)
    R1 = R0 * Rotation.from_rotvec([0.02, -0.01, 0.03])
    buf = TfBuffer()
    for t, R in ((0, R0), (2 * S, R1)):
        T = np.eye(4)
        T[:3, :3] = R.as_matrix()
        buf.set_transform("a", "b", T, t)
    expected = Slerp([0.0, 2.0], Rotation.concatenate([R0, R1]))([1.0]).as_matrix()[0]
    np.testing.assert_allclose(buf.lookup("a", "b", S)[:3, :3], expected, atol=1e-12)


def test_extrapolation_refused_past_tolerance_and_accepted_within():
    buf, T0, T1 = TfBuffer(), random_pose(), random_pose()
    buf.set_transform("panda_hand", "camera_link", T0, 10 * S)
    buf.set_transform("panda_hand", "camera_link", T1, 11 * S)
    buf.set_transform("world", "panda_hand", np.eye(4), 0, static=True)
    late = 11 * S + 32_500_000
    with pytest.raises(ExtrapolationError) as e:
        buf.lookup("world", "camera_link", late)
    msg = str(e.value)
    assert "'panda_hand' -> 'camera_link'" in msg and "'camera_link' into 'world'" in msg
    assert "32.500 ms into the future" in msg and "t=11.000000000 s" in msg
    assert e.value.future and e.value.gap_ns == 32_500_000 and e.value.child == "camera_link"
    assert isinstance(e.value, LookupError)
    with pytest.raises(ExtrapolationError, match=r"5\.000 ms into the past \(oldest sample t=10\.000000000 s"):
        buf.lookup("world", "camera_link", 10 * S - 5_000_000, tolerance_s=0.004)
    assert np.array_equal(buf.lookup("world", "camera_link", late, tolerance_s=0.05), T1)
    assert np.array_equal(buf.lookup("world", "camera_link", 10 * S - 5_000_000, tolerance_s=0.005), T0)
    assert not buf.can_transform("world", "camera_link", late)
    assert buf.can_transform("world", "camera_link", late, tolerance_s=0.0325)


def test_static_and_dynamic_links_mix_in_one_chain():
    buf, mount, J0, J1 = TfBuffer(), random_pose(), random_pose(), random_pose()
    buf.set_transform("base", "arm", J0, 100 * S)
    buf.set_transform("base", "arm", J1, 102 * S)
    buf.set_transform("arm", "tool", mount, 1 * S, static=True)  # static: its stamp does not matter
    np.testing.assert_array_equal(buf.lookup("base", "tool", 100 * S), J0 @ mount)
    np.testing.assert_allclose(buf.lookup("base", "tool", 101 * S), buf.lookup("base", "arm", 101 * S) @ mount,
                               atol=1e-14)
    assert buf.static_frames() == {"tool"} and buf.dynamic_frames() == {"arm"}
    assert buf.history("tool") == (1 * S,) and buf.history("arm") == (100 * S, 102 * S)
    with pytest.raises(ExtrapolationError, match="'base' -> 'arm'"):
        buf.lookup("base", "tool", 103 * S)


def test_long_chain_equals_the_product_of_its_links():
    stamps = [1 * S, 2 * S]
    buf, truth = arm_buffer(stamps)
    full = ARM + CAMERA[1:]
    for t in stamps:
        np.testing.assert_allclose(buf.lookup("world", "camera_optical_frame", t), product(full, truth, t),
                                   atol=1e-12)
        middle = full[full.index("panda_link3"):full.index("camera_link") + 1]
        np.testing.assert_allclose(buf.lookup("panda_link3", "camera_link", t), product(middle, truth, t),
                                   atol=1e-12)
    # Between samples: the chain is the product of the links each interpolated on its own.
    t = 1 * S + 300_000_000
    links = [buf.lookup(p, c, t) for p, c in zip(full[:-1], full[1:])]
    np.testing.assert_allclose(buf.lookup("world", "camera_optical_frame", t), np.linalg.multi_dot(links),
                               atol=1e-12)


def test_inverse_direction_and_frames_on_different_branches():
    buf, truth = arm_buffer([5 * S])
    finger = random_pose(0.05)
    buf.set_transform("panda_hand", "panda_leftfinger", finger, 0, static=True)
    T_w_cam = product(ARM + CAMERA[1:], truth, 5 * S)
    T_w_finger = product(ARM, truth, 5 * S) @ finger
    np.testing.assert_allclose(buf.lookup("camera_optical_frame", "world", 5 * S), invert_transform(T_w_cam),
                               atol=1e-12)
    np.testing.assert_allclose(buf.lookup("camera_optical_frame", "panda_leftfinger", 5 * S),
                               invert_transform(T_w_cam) @ T_w_finger, atol=1e-12)
    np.testing.assert_allclose(buf.lookup("panda_leftfinger", "camera_optical_frame", 5 * S),
                               invert_transform(T_w_finger) @ T_w_cam, atol=1e-12)
    assert np.array_equal(buf.lookup("panda_hand", "panda_hand", 5 * S), np.eye(4))


def test_unknown_frame_and_unconnected_trees_are_named():
    buf = TfBuffer()
    buf.set_transform("world", "camera_link", np.eye(4), 0, static=True)
    buf.set_transform("table", "mug", np.eye(4), 0, static=True)
    with pytest.raises(UnknownFrameError, match=r"frame 'camera_lnk' is unknown \(did you mean 'camera_link'\?\)"):
        buf.lookup("world", "camera_lnk", 0)
    with pytest.raises(UnknownFrameError, match="'zzz' is unknown"):
        buf.lookup("zzz", "world", 0)
    with pytest.raises(NotConnectedError) as e:
        buf.lookup("camera_link", "mug", 0)
    assert "'mug' into 'camera_link'" in str(e.value) and "'table' and 'world'" in str(e.value)
    assert isinstance(e.value, TransformError) and not buf.can_transform("camera_link", "mug", 0)
    assert buf.frames() == {"world", "camera_link", "table", "mug"}
    assert buf.parent_of("mug") == "table" and buf.parent_of("table") is None
    with pytest.raises(UnknownFrameError):
        buf.parent_of("nowhere")
    buf.clear()
    assert buf.frames() == set() and not buf.can_transform("world", "camera_link", 0)


def test_history_is_bounded_by_cache_and_sample_count():
    buf = TfBuffer(cache_s=1.0)
    for k in range(31):  # 0..3 s at 10 Hz
        buf.set_transform("a", "b", np.eye(4), k * 100_000_000)
    hist = buf.history("b")
    assert hist[0] == 2 * S and hist[-1] == 3 * S and len(hist) == 11
    with pytest.raises(ExtrapolationError, match="into the past"):
        buf.lookup("a", "b", 1 * S)
    small = TfBuffer(max_samples=3)
    for k in range(6):
        small.set_transform("a", "b", np.eye(4), (k + 1) * S)
    assert small.history("b") == (4 * S, 5 * S, 6 * S)
    small.set_transform("a", "b", random_pose(), 5 * S)  # same stamp: the sample is replaced, not doubled
    assert small.history("b") == (4 * S, 5 * S, 6 * S)


def test_late_sample_inside_cache_is_inserted_in_order_and_a_jump_back_clears():
    buf = TfBuffer(cache_s=10.0)
    for t in (100, 104, 105):
        buf.set_transform("a", "b", np.eye(4), t * S)
    buf.set_transform("a", "b", np.eye(4), 96 * S)  # late but within the cache: kept in order
    assert buf.history("b") == (96 * S, 100 * S, 104 * S, 105 * S)
    T = random_pose()
    buf.set_transform("a", "b", T, 3 * S)  # sim reset: 102 s back
    assert buf.history("b") == (3 * S,)
    assert np.array_equal(buf.lookup("a", "b", 0), T)


def test_reparenting_replaces_the_parent_and_its_history():
    buf, T = TfBuffer(), random_pose()
    buf.set_transform("world", "table", np.eye(4), 0, static=True)
    buf.set_transform("world", "gripper", np.eye(4), 0, static=True)
    buf.set_transform("table", "mug", np.eye(4), 1 * S)
    buf.set_transform("table", "mug", np.eye(4), 2 * S)
    buf.set_transform("gripper", "mug", T, 3 * S)  # picked up
    assert buf.parent_of("mug") == "gripper" and buf.history("mug") == (3 * S,)
    assert np.array_equal(buf.lookup("gripper", "mug", 3 * S), T)
    buf.set_transform("gripper", "mug", T, 0, static=True)  # kind switch replaces too
    assert "mug" in buf.static_frames() and "mug" not in buf.dynamic_frames()
    buf.set_transform("shelf", "lid", np.eye(4), 0, static=True)
    buf.set_transform("mug", "lid", np.eye(4), 0, static=True)
    assert "shelf" not in buf.frames()  # a parent left with no child is forgotten
    with pytest.raises(ValueError, match="loop"):
        buf.set_transform("mug", "world", np.eye(4), 0)
    with pytest.raises(ValueError, match="two different"):
        buf.set_transform("mug", "mug", np.eye(4), 0)


def test_stamp_zero_is_the_latest_common_time():
    buf, A, B = TfBuffer(), [random_pose() for _ in range(3)], [random_pose() for _ in range(2)]
    for k, T in enumerate(A):
        buf.set_transform("w", "a", T, (10 + k) * S)  # 10, 11, 12 s
    for k, T in enumerate(B):
        buf.set_transform("a", "b", T, (10 + k) * S + S // 2)  # 10.5, 11.5 s
    buf.set_transform("b", "c", random_pose(), 0, static=True)
    # The latest common time is 11.5 s, the newest that both dynamic links cover.
    np.testing.assert_array_equal(buf.lookup("w", "b", 0), buf.lookup("w", "b", 11 * S + S // 2))
    np.testing.assert_array_equal(buf.lookup("w", "a", 0), A[2])  # a single link: its newest sample
    np.testing.assert_array_equal(buf.lookup("b", "c", 0), buf.lookup("b", "c", 123 * S))  # static only
    buf.set_transform("w", "late", np.eye(4), 20 * S)
    buf.set_transform("late", "later", np.eye(4), 30 * S)
    with pytest.raises(ExtrapolationError, match=r"latest common time t=20\.000000000 s.*'late' -> 'later'"
                                                 r".*10000\.000 ms into the past"):
        buf.lookup("w", "later", 0)


def test_tq_helpers_round_trip_and_reject_bad_input():
    for _ in range(20):
        T = random_pose()
        t, q = tq_from_matrix(T)
        assert q[3] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(matrix_from_tq(t, q), T, atol=1e-12)
        np.testing.assert_allclose(matrix_from_tq(t, -q), T, atol=1e-12)
    q = np.array([0.1, -0.2, 0.3, 0.9])
    T = matrix_from_tq([1, 2, 3], 4.0 * q)  # not unit: normalised
    np.testing.assert_allclose(T[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(tq_from_matrix(T)[1], q / np.linalg.norm(q), atol=1e-12)
    with pytest.raises(ValueError, match="quaternion of frame 'cam' is zero"):
        matrix_from_tq([0, 0, 0], [0, 0, 0, 0], frame="cam")
    with pytest.raises(ValueError, match="quaternion of frame 'cam' is not finite"):
        matrix_from_tq([0, 0, 0], [0, 0, np.nan, 1], frame="cam")
    with pytest.raises(ValueError, match="translation of frame 'cam' is not finite"):
        matrix_from_tq([0, np.inf, 0], [0, 0, 0, 1], frame="cam")
    with pytest.raises(ValueError, match="must hold 4 numbers"):
        matrix_from_tq([0, 0, 0], [0, 0, 1], frame="cam")
    buf = TfBuffer()
    with pytest.raises(ValueError, match="'cam'"):
        buf.set_transform_tq("world", "cam", [0, 0, 0], [0, 0, 0, 0], 0)
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ValueError, match=r"'world' -> 'cam' is not rigid"):
        buf.set_transform("world", "cam", bad, 0)
    with pytest.raises(TypeError):
        buf.lookup("world", "cam", 1.5)  # float stamps have already lost nanoseconds
    assert buf.frames() == set()


def test_the_tq_path_stores_what_the_matrix_path_stores():
    """set_transform_tq builds its sample from the quaternion directly (no matrix round trip):
    lookups at the samples and between them equal the matrix path's, whatever the quaternion's
    sign or scale, and bad fields are refused with the same words."""
    by_matrix, by_tq = TfBuffer(), TfBuffer()
    for k in range(6):
        T = random_pose()
        t, q = tq_from_matrix(T)
        q = q * (-1.0 if k % 2 else 1.0) * (1.0 + 0.1 * k)
        by_matrix.set_transform("world", "cam", matrix_from_tq(t, q), k * S)
        by_tq.set_transform_tq("world", "cam", tuple(t), tuple(q), k * S)
    for stamp in (0, S, 2 * S + S // 3, 4 * S + S // 2, 5 * S):
        np.testing.assert_allclose(by_tq.lookup("world", "cam", stamp),
                                   by_matrix.lookup("world", "cam", stamp), atol=1e-12)
    for t, q, words in (([0, 0, 0], [0, 0, 0, 0], "is zero"), ([0, 0, 0], [0, 0, np.nan, 1], "is not finite"),
                        ([0, np.inf, 0], [0, 0, 0, 1], "translation of frame 'cam' is not finite"),
                        ([0, 0], [0, 0, 0, 1], "must hold 3 numbers"), ([0, 0, 0], [0, 0, 1], "must hold 4 numbers")):
        with pytest.raises(ValueError, match=words):
            by_tq.set_transform_tq("world", "cam", t, q, 9 * S)


def test_concurrent_set_and_lookup_do_not_raise():
    buf = TfBuffer(cache_s=0.5)
    buf.set_transform("world", "base", np.eye(4), 0, static=True)
    poses = [random_pose() for _ in range(8)]
    for child, parent in (("link", "base"), ("tool", "link")):
        buf.set_transform(parent, child, poses[0], 1)
    errors: list[BaseException] = []
    stop = threading.Event()

    def writer():
        try:
            for k in range(2, 3000):
                buf.set_transform("base", "link", poses[k % 8], k * 1_000_000)
                buf.set_transform("link", "tool", poses[(k + 3) % 8], k * 1_000_000)
        except BaseException as exc:
            errors.append(exc)
        finally:
            stop.set()

    def reader():
        try:
            n = 0
            while not stop.is_set() or n < 100:
                T = buf.lookup("tool", "world", 0)
                assert np.isfinite(T).all()
                buf.can_transform("world", "tool", 0)
                buf.frames()
                n += 1
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=writer), threading.Thread(target=reader)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=60)
    assert not errors, errors
    assert not any(th.is_alive() for th in threads)


def test_module_imports_no_ros():
    code = ("import sys, ros_common.tf_buffer; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'builtin_interfaces', 'rosidl_parser')"
            " or m.split('.')[0].endswith('_msgs') or m.startswith('rosidl')); print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[2],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
