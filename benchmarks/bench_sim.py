"""panda_sim benchmark: cloud render+publish time, achieved real-time factor, joint-tracking error.

Run from the repo root: python benchmarks/bench_sim.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_harness.processes import NodeProcess, claim_domain_id, ros_environment  # noqa: E402


def bench_cloud(n: int = 8) -> float:
    """Median seconds to render one 640x480 frame, build the PointCloud2 and publish it."""
    import rclpy
    from sensor_msgs.msg import PointCloud2

    from panda_description import CAMERA_FRAME, PandaKinematics, load_robot_config
    from panda_sim.depth_camera import CameraIntrinsics, DepthCamera, DepthNoise
    from panda_sim.scene import Scene
    from panda_sim.world import load_world
    from ros_common.cloud import xyz_to_cloud
    from ros_common.stamps import stamp_from_ns

    cfg = load_robot_config()
    scene = Scene(load_world("pick_place"), observation_q=cfg.observation_q)
    kin = PandaKinematics(cfg)
    cam = DepthCamera(CameraIntrinsics.from_vfov(), noise=DepthNoise(enabled=True))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_sim_cloud", context=ctx)
    pub = node.create_publisher(PointCloud2, "/bench/points", 1)
    T = kin.camera_pose(scene.joint_state()[0][:7])
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        pts = cam.capture(scene.client, T)
        pub.publish(xyz_to_cloud(pts, CAMERA_FRAME, stamp_from_ns(i + 1)))
        times.append(time.perf_counter() - t0)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    scene.close()
    return float(np.median(times))


def bench_tracking() -> tuple[float, float, float]:
    """A 1.5 s two-segment move of the hand by 12 cm with the node's controller settings:
    (median and max joint error during the motion [rad], hand error 0.5 s after the end [m])."""
    from panda_description import ARM_JOINTS, ARM_LIMITS, PandaKinematics, load_robot_config
    from panda_sim.controllers import ArmController, TrajPoint, validate_trajectory
    from panda_sim.scene import Scene
    from panda_sim.world import load_world

    cfg = load_robot_config()
    kin = PandaKinematics(cfg)
    scene = Scene(load_world("pick_place"), observation_q=cfg.observation_q)
    q = cfg.observation_q.copy()
    T_goal = kin.fk(q)
    T_goal[:3, 3] += [0.06, 0.05, -0.08]
    for _ in range(200):  # damped least squares, position and orientation
        T = kin.fk(q)
        R = T_goal[:3, :3] @ T[:3, :3].T
        e = np.r_[T_goal[:3, 3] - T[:3, 3], 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])]
        J = kin.jacobian(q)
        q = ARM_LIMITS.clip(q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), e))
    q0 = cfg.observation_q
    traj, _ = validate_trajectory(ARM_JOINTS, [TrajPoint(0.75, list((q0 + q) / 2)), TrajPoint(1.5, list(q))])
    arm = ArmController(q0)
    arm.start(traj, 0.0, q0)
    errs = []
    for k in range(int(2.0 * 240)):
        t = k / 240
        q_des, dq_des = arm.command(t)
        scene.command_arm(q_des, dq_des)
        scene.step()
        if t <= 1.5:
            errs.append(np.abs(scene.joint_state()[0][:7] - arm.command((k + 1) / 240)[0]).max())
    end = float(np.linalg.norm(kin.fk(scene.joint_state()[0][:7])[:3, 3] - T_goal[:3, 3]))
    scene.close()
    return float(np.median(errs)), float(np.max(errs)), end


def bench_rtf(seconds: float, rtf: float) -> float:
    """Sim seconds per wall second of the real node process, from /clock."""
    from rosgraph_msgs.msg import Clock

    from grasp_harness.probe import RosProbe
    from ros_common.qos import best_effort

    probe = RosProbe("bench_sim_probe")
    log = Path("/tmp") / f"bench_sim_{os.getpid()}.log"
    node = NodeProcess("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                                     "config/sim_params.yaml", "-p", f"real_time_factor:={rtf}"],
                       log, dict(os.environ)).start()
    try:
        clock = probe.latest(Clock, "/clock", best_effort())
        clock.wait(60)
        c0, w0 = clock.msg.clock, time.monotonic()
        time.sleep(seconds)
        c1, w1 = clock.msg.clock, time.monotonic()
        return ((c1.sec - c0.sec) + (c1.nanosec - c0.nanosec) * 1e-9) / (w1 - w0)
    finally:
        node.stop()
        probe.shutdown()


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="wall time per real-time-factor run")
    args = ap.parse_args()
    domain, _lock = claim_domain_id()
    os.environ.update(ros_environment(domain))
    t_cloud = bench_cloud()
    print(f"cloud render + publish (640x480, median of 8): {t_cloud * 1000:.0f} ms")
    med, mx, end = bench_tracking()
    print(f"joint tracking during a 1.5 s move: median {med * 1000:.2f} mrad, max {mx * 1000:.2f} mrad; "
          f"hand error 0.5 s after the end {end * 1000:.3f} mm")
    for rtf in (1.0, 0.0):
        print(f"achieved real-time factor (param real_time_factor={rtf:g}, camera 2 Hz): "
              f"{bench_rtf(args.seconds, rtf):.2f}")


if __name__ == "__main__":
    main()
