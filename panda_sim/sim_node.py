"""The `panda_sim` rclpy node: steps the pybullet scene and publishes clock, joint states, TF, the robot
description, depth cloud, ground truth; follows arm trajectories and serves the hand's GripperCommand."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rclpy
from control_msgs.action import GripperCommand
from geometry_msgs.msg import Pose, TransformStamped
from grasp_interfaces.msg import SimObject, SimObjects
from grasp_interfaces.srv import RemoveObject, ResetScene
from rclpy._rclpy_pybind11 import RCLError  # rclpy raises it, but exports it nowhere public
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.executors import SingleThreadedExecutor, TimeoutObject
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, JointState, PointCloud2
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

from panda_description import (
    ALL_JOINTS,
    CAMERA_FRAME,
    FINGER_MAX_M,
    PandaKinematics,
    load_robot_config,
)
from panda_description.urdf import robot_description
from panda_sim.clutter import ARRANGEMENTS, build_clutter
from panda_sim.controllers import (
    ArmController,
    GripperState,
    HandController,
    TrajectoryError,
    TrajPoint,
    gripper_goal_problem,
    validate_trajectory,
)
from panda_sim.depth_camera import CameraIntrinsics, DepthCamera, DepthNoise
from panda_sim.params import SimParams
from panda_sim.robot_tf import LinkTransform, RobotTf
from panda_sim.scene import ContactParams, Scene
from panda_sim.world import World, load_families, load_world
from ros_common import names, qos
from ros_common.cloud import xyz_to_cloud
from ros_common.node_main import StartupError, run_node
from ros_common.params import declare_params
from ros_common.stamps import ns_from_stamp, stamp_from_ns
from ros_common.tf_listener import transform_msg

NODE_NAME = "panda_sim"
GRIPPER_FEEDBACK_HZ = 10.0   # sim time, while a gripper goal runs
# How a gripper goal ended -> its terminal state and the log line. A stall succeeds, as with
# GripperActionController's allow_stalling: closing on an object is how a grasp ends.
GRIPPER_ENDS = {
    "reached": ("succeed", "reached"),
    "stalled": ("succeed", "stalled (held by an object)"),
    "canceled": ("canceled", "canceled: the fingers hold where they are"),
    "preempted": ("abort", "aborted: preempted by a new goal"),
    "reset": ("abort", "aborted: scene reset"),
}


def camera_info(intr: CameraIntrinsics, stamp, frame: str) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.width, msg.height = intr.width, intr.height
    msg.distortion_model, msg.d = "plumb_bob", [0.0] * 5
    msg.k = intr.K.reshape(-1).tolist()
    msg.r = np.eye(3).reshape(-1).tolist()
    msg.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def link_msg(link: LinkTransform, stamp) -> TransformStamped:
    return transform_msg(link.parent, link.child, link.translation, link.rotation, stamp)


def set_transform(msg: TransformStamped, link: LinkTransform) -> None:
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = link.translation
    r.x, r.y, r.z, r.w = link.rotation


def gripper_msg(msg_type, state: GripperState):
    """A GripperCommand Result or Feedback holding state."""
    return msg_type(position=state.gap_m, effort=state.effort_n, stalled=state.stalled,
                    reached_goal=state.reached_goal)


@dataclass
class HandGoal:
    """The running gripper goal; the physics loop completes `done` with (how it ended, state)."""

    handle: ServerGoalHandle
    done: Future
    t0_s: float


def trajectory_points(msg: JointTrajectory) -> list[TrajPoint]:
    return [TrajPoint(pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9, list(pt.positions),
                      list(pt.velocities), list(pt.accelerations), list(pt.effort)) for pt in msg.points]


class SimNode(Node):
    """Owns the Scene; all work happens in run(), callbacks only route to plain functions.

    The hand serves control_msgs/action/GripperCommand as ros2_control's GripperActionController
    with allow_stalling does: a goal succeeds reached (gap within hand_goal_tolerance_m) or
    stalled (a grasp: the fingers stopped on an object, still squeezing at max_effort); a new
    goal preempts (aborts) the running one; a cancel holds the fingers where they are; a goal
    with NaN/Inf is rejected with an error log. Results and feedback: position = gap [m],
    effort = mean |finger effort| [N].
    """

    def __init__(self, argv: Sequence[str] | None = None):
        super().__init__(NODE_NAME)
        # live: the output rates, read by step_once at every step
        self.params = P = declare_params(self, SimParams, argv, on_change=self._on_params)
        self.rtf = P.real_time_factor
        cfg = load_robot_config()
        self.q_obs = cfg.observation_q
        self.kin = PandaKinematics(cfg)
        self.urdf = robot_description(cfg)
        self.tf = RobotTf(self.urdf)
        self.worlds_dir = P.worlds_path
        contact = ContactParams(solver_iterations=P.solver_iterations,
                                finger_lateral_friction=P.finger_friction,
                                arm_position_gain=P.arm_position_gain,
                                arm_velocity_gain=P.arm_velocity_gain)
        self.scene = Scene(None, gui=P.gui, physics_hz=P.physics_hz, contact=contact,
                           observation_q=self.q_obs)
        self.intr = CameraIntrinsics.from_vfov(P.camera_width, P.camera_height, P.camera_vfov_deg)
        noise = DepthNoise(P.depth_noise, P.depth_noise_baseline_m, P.depth_noise_sigma_px,
                           P.depth_noise_dropout)
        self.camera = DepthCamera(self.intr, P.camera_near_m, P.camera_far_m,
                                  P.camera_min_range_m, P.camera_max_range_m, noise, seed=P.seed)
        self.arm = ArmController(self.q_obs)
        self.hand = HandController(P.default_grip_force_n, P.hand_speed_mps, P.hand_goal_tolerance_m,
                                   P.hand_stall_timeout_s)
        self.hand_goal: HandGoal | None = None
        self._hand_done: dict[bytes, Future] = {}   # goal id -> what its execute task awaits
        self.step_count = 0
        self.hz = P.physics_hz
        self._next = {}
        err = self._reset(P.world, P.clutter_arrangement, P.clutter_num_objects, P.seed,
                          P.clutter_families)
        if err:
            raise StartupError(err)

        self.pub_clock = self.create_publisher(Clock, names.CLOCK, 10)
        self.pub_js = self.create_publisher(JointState, names.JOINT_STATES, 50)
        # Reliable depth 1: reaches best-effort (sensor-data) and reliable depth-1 readers.
        self.pub_cloud = self.create_publisher(PointCloud2, names.CLOUD, qos.reliable(1))
        self.pub_info = self.create_publisher(CameraInfo, names.CAMERA_INFO, qos.reliable(1))
        self.pub_objects = self.create_publisher(SimObjects, names.SIM_OBJECTS, qos.latched())
        self.pub_description = self.create_publisher(String, names.ROBOT_DESCRIPTION, qos.latched())
        self.pub_description.publish(String(data=self.urdf))
        self.pub_tf = self.pub_tf_static = None
        self._tf_msg = None
        if P.publish_tf:
            # tf2's broadcasters: /tf reliable volatile depth 100; /tf_static latched, depth 1,
            # holding every static transform in one message.
            self.pub_tf = self.create_publisher(TFMessage, names.TF, qos.reliable(100))
            self.pub_tf_static = self.create_publisher(TFMessage, names.TF_STATIC, qos.latched())
            stamp = stamp_from_ns(self.now_ns())
            self.pub_tf_static.publish(TFMessage(transforms=[link_msg(s, stamp) for s in self.tf.static()]))
            # Built once; each joint state only rewrites stamps and numbers (publish serialises).
            q0, _, _ = self.scene.joint_state()
            self._tf_msg = TFMessage(transforms=[link_msg(s, stamp)
                                                 for s in self.tf.moving(ALL_JOINTS, q0.tolist())])
        self.create_subscription(JointTrajectory, names.ARM_TRAJECTORY, self._on_arm, 10)
        self.gripper_server = ActionServer(
            self, GripperCommand, names.GRIPPER_COMMAND, self._execute_gripper,
            goal_callback=self._on_gripper_goal, handle_accepted_callback=self._on_gripper_accepted,
            cancel_callback=self._on_gripper_cancel)
        self.create_service(ResetScene, names.SIM_RESET, self._on_reset)
        self.create_service(RemoveObject, names.SIM_REMOVE_OBJECT, self._on_remove)
        self.get_logger().info(
            f"panda_sim: world '{P.world}', {len(self.scene.objects)} objects, physics {self.hz:g} Hz, "
            f"real_time_factor {self.rtf:g}, camera {self.intr.width}x{self.intr.height} "
            f"fx=fy={self.intr.fx:.1f} cx={self.intr.cx} cy={self.intr.cy} at {P.camera_rate_hz:g} Hz, "
            f"depth noise {'on' if noise.enabled else 'off'}")

    def _on_params(self, params: SimParams) -> None:
        """A valid live set: the next step reads it."""
        self.params = params

    # ------------------------------------------------------------------ time
    def now_ns(self) -> int:
        """Sim time [ns] = steps * 1e9 // physics_hz: exact integers, monotone."""
        return self.step_count * 1_000_000_000 // int(round(self.hz))

    def _due(self, key: str, rate_hz: float, t_ns: int) -> bool:
        """True at the first step at or after each multiple of 1/rate_hz of sim time."""
        if rate_hz <= 0:
            return False
        nxt = self._next.get(key, 0)
        if t_ns < nxt:
            return False
        period = int(1e9 / rate_hz)
        while nxt <= t_ns:
            nxt += period
        self._next[key] = nxt
        return True

    # ------------------------------------------------------------------ callbacks (route only)
    def _on_arm(self, msg: JointTrajectory):
        self.accept_arm(msg.joint_names, trajectory_points(msg), ns_from_stamp(msg.header.stamp))

    def _on_gripper_goal(self, goal: GripperCommand.Goal) -> GoalResponse:
        problem = gripper_goal_problem(goal.command.position, goal.command.max_effort)
        if problem:
            self.get_logger().error(f"gripper goal rejected: {problem}; the hand keeps its current goal")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_gripper_accepted(self, handle: ServerGoalHandle) -> None:
        # Started here, in acceptance order: execute tasks of goals accepted together may run
        # in any order.
        self.start_gripper_goal(handle)
        handle.execute()

    def _on_gripper_cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        if self.hand_goal is None or self.hand_goal.handle is not handle:
            return CancelResponse.REJECT   # it has ended already: its result is on its way
        self.hand.hold_here(self.fingers()[0])
        self.end_gripper_goal("canceled")
        return CancelResponse.ACCEPT

    async def _execute_gripper(self, handle: ServerGoalHandle) -> GripperCommand.Result:
        # Awaiting (not blocking): the physics loop's spin_once resumes this task until the
        # loop completes the future.
        how, state = await self._hand_done.pop(bytes(handle.goal_id.uuid))
        getattr(handle, GRIPPER_ENDS[how][0])()
        return gripper_msg(GripperCommand.Result, state)

    def _on_reset(self, req: ResetScene.Request, res: ResetScene.Response):
        err = self._reset(req.world or self.params.world, req.arrangement or "packed",
                          int(req.num_objects) or 5, int(req.seed),
                          req.families or self.params.clutter_families)
        res.success = err is None
        res.message = err or f"world '{req.world or self.params.world}': {sorted(self.scene.objects)}"
        self.publish_objects(self.now_ns())
        return res

    def _on_remove(self, req: RemoveObject.Request, res: RemoveObject.Response):
        res.success = self.scene.remove_object(req.name)
        res.message = (f"removed '{req.name}'" if res.success
                       else f"no object named '{req.name}'; objects: {sorted(self.scene.objects)}")
        self.publish_objects(self.now_ns())
        return res

    # ------------------------------------------------------------------ plain logic
    def _start_ns(self, stamp_ns: int) -> float:
        """Trajectory start [s sim time]: header.stamp, or receipt when the stamp is zero."""
        return (stamp_ns if stamp_ns else self.now_ns()) * 1e-9

    def accept_arm(self, names, points, stamp_ns: int) -> str | None:
        try:
            traj, _ = validate_trajectory(names, points)
        except TrajectoryError as e:
            self.get_logger().error(f"arm trajectory rejected: {e}; the arm keeps its current motion")
            return str(e)
        t0 = self._start_ns(stamp_ns)
        # Start from the commanded (not measured) state so a replaced trajectory is smooth.
        q_cmd, dq_cmd = self.arm.command(self.now_ns() * 1e-9)
        self.arm.start(traj, t0, q_cmd, dq_cmd)
        self.get_logger().info(f"arm trajectory accepted: {len(points)} points over {traj.duration:.3f} s "
                               f"({self.arm.follower.mode})")
        return None

    def fingers(self) -> tuple[np.ndarray, np.ndarray]:
        """Finger positions [m] and applied efforts [N] now."""
        q, _, tau = self.scene.joint_state()
        return q[7:], tau[7:]

    def start_gripper_goal(self, handle: ServerGoalHandle) -> None:
        """Aborts the running goal (with the state it reached) and starts this one."""
        if self.hand_goal is not None:
            self.end_gripper_goal("preempted")
        cmd, t_s = handle.request.command, self.now_ns() * 1e-9
        self.hand.start(cmd.position, cmd.max_effort, t_s, self.fingers()[0])
        self._hand_done[bytes(handle.goal_id.uuid)] = done = Future()
        self.hand_goal = HandGoal(handle, done, t_s)
        asked = "" if self.hand.goal_gap_m == cmd.position else f" (asked {cmd.position * 1e3:.1f} mm)"
        default = " (default)" if cmd.max_effort <= 0 else ""
        self.get_logger().info(f"gripper goal accepted: gap {self.hand.goal_gap_m * 1e3:.1f} mm{asked}, "
                               f"force {self.hand.force_n:.1f} N{default}")

    def end_gripper_goal(self, how: str) -> None:
        """Completes the running goal's future with the latest state; its task ends the goal."""
        goal, self.hand_goal = self.hand_goal, None
        st = self.hand.state
        goal.done.set_result((how, st))
        self.get_logger().info(f"gripper goal {GRIPPER_ENDS[how][1]}: gap {st.gap_m * 1e3:.1f} mm, "
                               f"effort {st.effort_n:.1f} N after {self.now_ns() * 1e-9 - goal.t0_s:.3f} s")

    def update_gripper_goal(self, t_ns: int) -> None:
        """Evaluates the running goal on this step's fingers: ends it, or sends feedback."""
        st = self.hand.observe(t_ns * 1e-9, *self.fingers())
        if st.finished:
            self.end_gripper_goal("reached" if st.reached_goal else "stalled")
        elif self._due("gripper_feedback", GRIPPER_FEEDBACK_HZ, t_ns):
            self.hand_goal.handle.publish_feedback(gripper_msg(GripperCommand.Feedback, st))

    def _reset(self, world: str, arrangement: str, num_objects: int, seed: int,
               families: str) -> str | None:
        """Rebuilds the scene; the robot returns to the observation pose, hand open. A
        clutter world draws its objects from worlds/<families>.yaml; the sim may show the
        held-out meshes (the training scenes refuse them, graspnet_train.scenes)."""
        try:
            if world == "clutter":
                if arrangement not in ARRANGEMENTS:
                    return f"arrangement must be one of {ARRANGEMENTS}, got '{arrangement}'"
                # Clutter goes on the pick_place table, the robot out of the way first.
                table = load_world("pick_place", self.worlds_dir).table
                self.scene.load_world(World("clutter", table, []))
                self.scene.reset_robot(self.q_obs)
                build_clutter(self.scene, arrangement, num_objects, seed,
                              families=load_families(self.worlds_dir / f"{families}.yaml"),
                              allow_eval_meshes=True)
            else:
                self.scene.load_world(load_world(world, self.worlds_dir))
        except (ValueError, FileNotFoundError, KeyError) as e:
            return f"reset failed: {e}"
        self.scene.reset_robot(self.q_obs)
        self.arm.hold(self.q_obs)
        if self.hand_goal is not None:
            self.end_gripper_goal("reset")
        self.hand.reset(FINGER_MAX_M)
        return None

    def publish_joint_state(self, t_ns: int) -> np.ndarray:
        q, dq, tau = self.scene.joint_state()
        msg = JointState()
        msg.header.stamp = stamp_from_ns(t_ns)
        msg.name = list(ALL_JOINTS)
        msg.position, msg.velocity, msg.effort = q.tolist(), dq.tolist(), tau.tolist()
        self.pub_js.publish(msg)
        if self.pub_tf is not None:
            self.publish_tf(msg.header.stamp, msg.position)
        return q

    def publish_tf(self, stamp, positions) -> None:
        """The moving joints' transforms at a joint state, with exactly its stamp (what
        robot_state_publisher makes of it)."""
        links = self.tf.moving(ALL_JOINTS, positions)
        for m, link in zip(self._tf_msg.transforms, links):
            m.header.stamp = stamp
            set_transform(m, link)
        self.pub_tf.publish(self._tf_msg)

    def publish_cloud(self, t_ns: int, q: np.ndarray):
        """Renders from the camera pose that FK gives at q, the q published with this stamp."""
        pts = self.camera.capture(self.scene.client, self.kin.camera_pose(q[:7]))
        stamp = stamp_from_ns(t_ns)
        self.pub_info.publish(camera_info(self.intr, stamp, CAMERA_FRAME))
        self.pub_cloud.publish(xyz_to_cloud(pts, CAMERA_FRAME, stamp))

    def publish_objects(self, t_ns: int):
        msg = SimObjects()
        msg.header.stamp, msg.header.frame_id = stamp_from_ns(t_ns), "world"
        for g in self.scene.ground_truth():
            o = SimObject(name=g["name"], shape=g["shape"], top_z=g["top_z"])
            T = g["pose"]
            o.pose = Pose()
            o.pose.position.x, o.pose.position.y, o.pose.position.z = (float(v) for v in T[:3, 3])
            qx, qy, qz, qw = Rotation.from_matrix(T[:3, :3]).as_quat()
            o.pose.orientation.x, o.pose.orientation.y = float(qx), float(qy)
            o.pose.orientation.z, o.pose.orientation.w = float(qz), float(qw)
            o.dimensions.x, o.dimensions.y, o.dimensions.z = (float(v) for v in g["dimensions"])
            msg.objects.append(o)
        self.pub_objects.publish(msg)

    def step_once(self):
        """Command, step physics, then publish what is due at the new instant."""
        t = self.now_ns() * 1e-9
        q_des, dq_des = self.arm.command(t)
        self.scene.command_arm(q_des, dq_des)
        f_tgt, f_force = self.hand.command(t)
        self.scene.command_fingers(f_tgt, f_force)
        self.scene.step()
        self.step_count += 1
        t_ns = self.now_ns()
        if self.hand_goal is not None:
            self.update_gripper_goal(t_ns)
        P = self.params
        if self._due("clock", P.clock_rate_hz, t_ns):
            self.pub_clock.publish(Clock(clock=stamp_from_ns(t_ns)))
        cam = self._due("camera", P.camera_rate_hz, t_ns)
        if cam or self._due("js", P.joint_state_rate_hz, t_ns):
            q = self.publish_joint_state(t_ns)
            if cam:
                self.publish_cloud(t_ns, q)
        if self._due("objects", P.objects_rate_hz, t_ns):
            self.publish_objects(t_ns)

    def run(self, executor):
        wall0, sim0 = time.monotonic(), 0.0
        # One rclpy wait costs ~1-2 ms of CPU here (it rebuilds the wait set): callbacks are
        # served every spin_every steps (~60 Hz of sim time), and the steps between only
        # sleep to hold the real-time factor. Waiting in rclpy after every 240 Hz step cost
        # the sim ~0.1 core that the detector on the same CPU could use.
        spin_every = max(1, int(round(self.hz / self.params.spin_rate_hz)))
        # Every spin_once gets this one object: rclpy restarts its callback generator whenever
        # spin_once's arguments change, and a restarted one serves in-progress tasks (a running
        # gripper goal) first, so varying float timeouts would starve every other callback
        # (cancels, new goals) while a goal runs. rclpy's spin_until_future_complete does the same.
        wait = TimeoutObject(0.0)

        def spin(timeout_s: float) -> None:
            wait.timeout = timeout_s
            executor.spin_once(timeout_sec=wait)

        while rclpy.ok(context=self.context):
            try:
                self.step_once()
                serve = self.step_count % spin_every == 0
                if self.rtf <= 0:
                    if serve:
                        spin(0.0)
                    continue
                sim_t = self.now_ns() * 1e-9
                lag = (time.monotonic() - wall0) - (sim_t - sim0) / self.rtf
                if lag > 0.5:  # too slow to keep up (e.g. rendering): don't burst to catch up
                    wall0, sim0 = time.monotonic(), sim_t
                # A serving step waits for callbacks in rclpy until the step is due (or spins
                # once when already late); the other steps sleep.
                due = wall0 + (sim_t - sim0) / self.rtf
                spun = False
                while rclpy.ok(context=self.context) and (rem := due - time.monotonic()) > 0:
                    if serve:
                        spin(rem)     # returns early after a callback: wait out the rest
                        spun = True
                    else:
                        time.sleep(rem)
                if serve and not spun:
                    spin(0.0)
            except RCLError:
                # SIGINT shuts the context down between the loop's check and a publish or a
                # wait (seen under load): that is a clean stop, not a crash (exit 0).
                if rclpy.ok(context=self.context):
                    raise
                break

    def close(self):
        self.scene.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(SimNode, argv, name=NODE_NAME, executor_factory=SingleThreadedExecutor,
                    spin=lambda node, executor: node.run(executor))


if __name__ == "__main__":
    sys.exit(main())
