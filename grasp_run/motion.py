"""The executor's hands on the robot: arm trajectories, gripper goals, waits in node time, stops.

Waits run in node time (sim time under use_sim_time) with a wall-clock backstop, and
poll the pick's PickProgress, so a cancel is seen within one poll: while the arm moves it
is stopped with a smooth deceleration from where its controller is (not a jump), while
the gripper moves its goal is cancelled and the fingers stay where they are.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus
from control_msgs.action import GripperCommand
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from grasp_run.params import ExecutorParams
from grasp_run.progress import Cancelled, PickProgress
from grasp_run.ros_convert import trajectory_to_msg
from grasp_run.timing import Trajectory, state_at, stopping_trajectory
from ros_common import names
from ros_common.action_client import SafeActionClient
from ros_common.joint_states import JointHistory, JointSample

WALL_TIMEOUT_FACTOR = 20.0       # wall-clock backstop when node time stalls
POLL_S = 0.01
GOAL_ANSWER_S = 5.0              # the gripper controller accepts or rejects a goal within this
SERVER_WAIT_S = 5.0              # wall time to wait for the gripper controller to appear
STOP_SETTLE_S = 0.5              # after a stop, this long for the arm to come to rest ...
REST_SPAN_NS = 50_000_000        # ... judged by joint states this far apart [ns]
REST_MOTION_RAD = 1e-3           # ... moving less than this


class StageFailed(RuntimeError):
    """A stage of the run failed; str() is the reason for the response."""


class RobotMotion:
    """Sends the arm's trajectories and the hand's GripperCommand goals of one node and waits
    for them; `progress` is the pick in progress (a fresh one between picks)."""

    def __init__(self, node: Node, joints: JointHistory, params: Callable[[], ExecutorParams],
                 callback_group=None):
        self.node, self.joints, self._params = node, joints, params
        self.progress = PickProgress()
        self.stop_requested = threading.Event()    # grasp_run/stop: halt whatever moves
        self._state_wall_s: float | None = None     # wall time of the last joint state received
        self._clock = (0, time.monotonic())         # (node time [ns], wall time it was first seen)
        self.pub_arm = node.create_publisher(JointTrajectory, names.ARM_TRAJECTORY, 10)
        self.gripper = SafeActionClient(node, GripperCommand, names.GRIPPER_COMMAND,
                                    callback_group=callback_group)

    def begin(self, progress: PickProgress) -> None:
        """A run starts: its progress is polled by every wait, with grasp_run/stop; a stop
        asked for before it does not carry over."""
        self.stop_requested.clear()
        progress.stop_requested = self.stop_requested.is_set
        self.progress = progress

    @property
    def params(self) -> ExecutorParams:
        return self._params()

    # ------------------------------------------------------------------ state and time
    def note_joint_state(self) -> None:
        """A joint state arrived (the subscription calls this)."""
        self._state_wall_s = time.monotonic()

    def measured(self) -> JointSample:
        latest = self.joints.latest()
        if latest is None:
            raise StageFailed(f"no {self.node.resolve_topic_name(names.JOINT_STATES)}")
        return latest

    def state_after_now(self, timeout_s: float = 1.0) -> JointSample:
        """The first joint state stamped at or after now (node time): what the robot is
        after an event just reported on another channel (a gripper result), not before it."""
        now_ns = self.node.get_clock().now().nanoseconds
        self.wait_for(lambda: self.measured().stamp_ns >= now_ns, timeout_s)
        return self.measured()

    def require_live_state(self) -> None:
        """Joint states keep arriving and node time advances, or StageFailed says which
        stopped: a run must not act on the last state of a robot that is gone."""
        limit = self.params.joint_state_timeout_s
        topic = self.node.resolve_topic_name(names.JOINT_STATES)
        if self._state_wall_s is None:
            raise StageFailed(f"no joint state received on {topic} yet")
        quiet = time.monotonic() - self._state_wall_s
        if quiet > limit:
            raise StageFailed(f"no joint state for {quiet:.1f} s on {topic}: the robot driver or sim "
                              "stopped")
        now_ns, wall = self.node.get_clock().now().nanoseconds, time.monotonic()
        if now_ns != self._clock[0]:
            self._clock = (now_ns, wall)
        elif wall - self._clock[1] > limit:
            raise StageFailed(f"node time has not advanced for {wall - self._clock[1]:.1f} s (no "
                              "/clock under use_sim_time): the sim stopped")

    def now_s(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def require_clock(self) -> None:
        """With use_sim_time and no /clock yet, node time stands at zero: say so instead of
        waiting on a clock that does not run."""
        if self.node.get_clock().now().nanoseconds == 0:
            raise StageFailed("use_sim_time is true but no /clock message has arrived: start the "
                              "simulator, or run the executor with -p use_sim_time:=false")

    def wait_for(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Polls done() until true or timeout_s of node time pass; raises Cancelled when the
        pick is cancelled meanwhile."""
        self.require_clock()
        t_end = self.now_s() + timeout_s
        wall_end = time.monotonic() + WALL_TIMEOUT_FACTOR * timeout_s
        while rclpy.ok(context=self.node.context):
            self.progress.check()
            self.require_live_state()
            if done():
                return True
            if self.now_s() > t_end or time.monotonic() > wall_end:
                return done()
            time.sleep(POLL_S)
        return False

    # ------------------------------------------------------------------ arm
    def run_arm(self, traj: Trajectory) -> None:
        """Sends traj if the arm is at its start, waits until it arrived; on a cancel, stops
        the arm and raises Cancelled with stopped_q set."""
        p = self.params
        gap = np.abs(self.measured().q - traj.start).max()
        if gap > p.start_tolerance_rad:
            raise StageFailed(f"measured joint state is {gap:.3f} rad from the trajectory's first "
                              f"point (tolerance {p.start_tolerance_rad} rad): not sent")
        self.pub_arm.publish(trajectory_to_msg(traj))  # zero stamp: start on receipt
        t_sent = self.now_s()

        def arrived() -> bool:
            return (self.now_s() - t_sent >= traj.duration_s
                    and np.abs(self.measured().q - traj.end).max() <= p.goal_tolerance_rad)

        timeout_s = traj.duration_s + p.segment_timeout_margin_s
        try:
            ok = self.wait_for(arrived, timeout_s)
        except Cancelled as c:
            c.stopped_q = self.stop_arm(traj, self.now_s() - t_sent)
            raise
        if not ok:
            err = np.abs(self.measured().q - traj.end).max()
            raise StageFailed(f"did not reach the trajectory's end within {timeout_s:.1f} s "
                              f"(off by {err:.3f} rad, tolerance {p.goal_tolerance_rad} rad)")

    def stop_arm(self, traj: Trajectory, t_s: float) -> np.ndarray:
        """Replaces traj, t_s into it, by a smooth stop; returns where the arm came to rest."""
        q, dq = state_at(traj, t_s)
        stop = stopping_trajectory(q, dq)
        self.pub_arm.publish(trajectory_to_msg(stop))
        t_end = self.now_s() + stop.duration_s
        wall_end = time.monotonic() + WALL_TIMEOUT_FACTOR * (stop.duration_s + STOP_SETTLE_S)
        ref = None      # a joint state at least REST_SPAN_NS older than the next compared
        while self.now_s() < t_end + STOP_SETTLE_S and time.monotonic() < wall_end:
            time.sleep(POLL_S)
            if self.now_s() < t_end:
                continue
            now = self.measured()
            if ref is None or now.stamp_ns - ref.stamp_ns >= REST_SPAN_NS:
                if ref is not None and np.abs(now.q - ref.q).max() < REST_MOTION_RAD:
                    break
                ref = now
        return self.measured().q

    # ------------------------------------------------------------------ gripper
    def move_gripper(self, gap_m: float, max_effort_n: float, timeout_s: float) -> GripperCommand.Result:
        """One GripperCommand goal (gap between the fingers [m], force limit [N]), waited for;
        on a cancel the goal is cancelled (the fingers stay where they are) and Cancelled
        raised."""
        server = self.node.resolve_topic_name(names.GRIPPER_COMMAND)
        if not self.gripper.server_is_ready() and not self.gripper.wait_for_server(SERVER_WAIT_S):
            raise StageFailed(f"no gripper controller: no control_msgs/action/GripperCommand server "
                              f"at {server} (start the simulator, or the hand's controller)")
        goal = GripperCommand.Goal()
        goal.command.position, goal.command.max_effort = float(gap_m), float(max_effort_n)
        sent = self.gripper.send_goal_async(goal)
        if not self.wait_for(sent.done, GOAL_ANSWER_S) or not sent.result().accepted:
            raise StageFailed(f"the gripper controller at {server} did not accept the goal "
                              f"(gap {gap_m * 1e3:.1f} mm, {max_effort_n:g} N)")
        handle = sent.result()
        result = handle.get_result_async()
        try:
            ok = self.wait_for(result.done, timeout_s)
        except Cancelled:
            handle.cancel_goal_async()
            raise
        if not ok:
            handle.cancel_goal_async()
            raise StageFailed(f"the gripper did not finish within {timeout_s:.1f} s (goal gap "
                              f"{gap_m * 1e3:.1f} mm): cancelled it")
        answer = result.result()
        if answer.status != GoalStatus.STATUS_SUCCEEDED:
            raise StageFailed(f"the gripper goal ended with status {answer.status} (not succeeded): "
                              f"gap {answer.result.position * 1e3:.1f} mm")
        return answer.result
