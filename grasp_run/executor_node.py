"""The grasp_run executor node: /grasp_run/start screens, pre-plans and replays a pick; /reset.

The robot model (Pinocchio kinematics and collision meshes) is built at startup from the
URDF file `urdf_path`, or, by default, from the URDF text on robot_description (latched),
waited for `robot_description_timeout_s`; if none arrives the package's own URDF is used,
with a warning. Clouds are brought into `world_frame` by TF at their stamp
(`frame_source:=tf`, /tf and /tf_static) or by forward kinematics of the joint state at
their stamp (`frame_source:=fk`).
"""

import copy
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import rclpy
from grasp_interfaces.action import Pick
from grasp_interfaces.msg import BestGrasp
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.wait_for_message import wait_for_message
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from grasp_run.grip import GripPlan, held_wider, is_open, judge_grip, unmoved_fingers_why
from grasp_run.motion import RobotMotion, StageFailed
from grasp_run.outcome import PickOptions, PickOutcome
from grasp_run.params import ExecutorParams
from grasp_run.progress import SCREENING_STAGES, Cancelled, Feedback, PickProgress
from grasp_run.ros_convert import candidates_from_best, feedback_msg, hand_path_markers, pick_result_msg
from grasp_run.run_events import RunEvents
from grasp_run.screening import Planner, ScreeningResult, Selection
from grasp_run.snapshot import SnapshotError, StampedBuffer, TfFrames, cloud_in_world, take_snapshot
from grasp_run.snapshot_file import save_snapshot
from grasp_run.view_fusion import FusionSwitch
from panda_description import FINGER_MAX_M, TCP_FRAME, URDF_PATH, PandaKinematics
from ros_common import names, qos
from ros_common.joint_states import JointHistory
from ros_common.node_main import StartupError, run_node
from ros_common.params import declare_params
from ros_common.stamps import ns_from_stamp
from ros_common.tf_buffer import TransformError
from ros_common.tf_listener import TfListener, frame_name
from ros_common.worker_thread import in_thread

NODE_NAME = "grasp_run_executor"
BUSY = "busy: a run is in progress"
GRIPPER_MOVE_S = 1.6             # the slowest finger travel plus the hand's stall window [s]
OPEN_EFFORT_N = 20.0
FINGERS_MOVED_M = 0.001          # a close that changed the opening less did not move them
RESET_SELF_MARGIN_M = 0.03       # at reset, a just-released object may still touch the fingers
POLL_S = 0.01
# A node that joins late gets latched topics (/tf_static) on the writer's next heartbeat:
# up to Fast DDS's 3 s period after it matched. A start waits this long for TF to place
# its cloud before the snapshot reports what is missing.
TF_WAIT_S = 4.0
# A further detection (Pick goal's `detections`) waits this long [s, node time] for a
# BestGrasp from a newer cloud: the detector's rate is 1 Hz by default.
NEXT_DETECTION_WAIT_S = 20.0


class ExecutorNode(Node):
    def __init__(self, argv: Sequence[str] | None = None):
        super().__init__(NODE_NAME)
        self.params = declare_params(self, ExecutorParams, argv, on_change=self._on_params)
        self.next_params = self.params          # a valid live set; the next run takes it
        self.tf: TfListener | None = None
        self.tf_frames: TfFrames | None = None
        if self.params.frame_source == "tf":
            self.tf = TfListener(self)
            self.tf_frames = TfFrames(self.tf.buffer, frame_name(self.params.world_frame))
        self.planner = Planner(self.params, self.robot_model())
        self.kin = self.planner.kin
        self.busy = threading.Lock()
        self.holding: GripPlan | None = None   # what the fingers hold on, from CLOSE to LIFT
        self.run_notes: list[str] = []          # warnings of the run in progress, for the answer
        self.next_look = 0                      # /grasp_run/look's next look_around_q; reset: 0
        self.best: BestGrasp | None = None
        self.best_lock = threading.Lock()
        self.clouds = StampedBuffer(self.params.cloud_buffer_size)
        self.joints = JointHistory(horizon_s=self.params.joint_state_buffer_s)
        group = ReentrantCallbackGroup()
        self.create_subscription(BestGrasp, names.BEST_GRASP, self._on_best, qos.latched(),
                                 callback_group=group)
        self.create_subscription(PointCloud2, names.CLOUD, self._on_cloud, qos.reliable(5),
                                 callback_group=group)
        self.create_subscription(JointState, names.JOINT_STATES, self._on_joints, 50,
                                 callback_group=group)
        self.motion = RobotMotion(self, self.joints, lambda: self.params, callback_group=group)
        self.fusion = FusionSwitch(self, self.params.detector_node, callback_group=group)
        self.pub_path = self.create_publisher(MarkerArray, names.PLANNED_PATH, qos.latched())
        self.events = RunEvents(self, frame_name(self.params.world_frame))
        self.create_service(Trigger, names.START, self._on_start, callback_group=group)
        self.create_service(Trigger, names.RESET, self._on_reset, callback_group=group)
        self.create_service(Trigger, names.LOOK, self._on_look, callback_group=group)
        self.create_service(Trigger, names.STOP, self._on_stop, callback_group=group)
        self.pick_server = ActionServer(self, Pick, names.PICK, execute_callback=self._execute_pick,
                                        goal_callback=self._on_pick_goal,
                                        cancel_callback=lambda _: CancelResponse.ACCEPT,
                                        callback_group=group)
        services = ", ".join([f"{self.resolve_topic_name(names.PICK)} (action)"]
                             + [self.resolve_service_name(n)
                                for n in (names.START, names.RESET, names.LOOK, names.STOP)])
        source = (f"{names.TF} + {names.TF_STATIC}" if self.tf is not None else
                  f"forward kinematics of {self.resolve_topic_name(names.JOINT_STATES)}")
        self.get_logger().info(f"grasp_run executor ready: {services}; clouds into "
                               f"'{self.params.world_frame}' by {source}")

    # ------------------------------------------------------------------ robot model
    def robot_model(self) -> PandaKinematics:
        """The Pinocchio model: from urdf_path, else from robot_description (waited for),
        else, with a warning, from the package's own URDF. StartupError when the given file or
        text cannot be read as the Panda, or lacks base_frame."""
        p, log = self.params, self.get_logger()
        if p.urdf_path:
            path = Path(p.urdf_path).expanduser()
            if not path.is_file():
                raise StartupError(f"urdf_path {str(path)!r} is not a file")
            try:
                kin = PandaKinematics(urdf=path)
            except (RuntimeError, ValueError) as e:
                raise StartupError(f"cannot build the robot model from urdf_path {str(path)!r}: {e}") from None
            log.info(f"robot model from urdf_path {path}")
        else:
            topic = self.resolve_topic_name(names.ROBOT_DESCRIPTION)
            timeout = p.robot_description_timeout_s
            log.info(f"waiting up to {timeout:g} s for the robot model on {topic} (std_msgs/String, "
                     f"latched) ...")
            xml = self._wait_robot_description(timeout)
            if xml is None:
                log.warning(f"no robot model on {topic} within {timeout:g} s: using the package's own "
                            f"URDF {URDF_PATH} (start what publishes {topic}, e.g. the simulator, or "
                            f"set urdf_path)")
                kin = PandaKinematics()
            else:
                try:
                    kin = PandaKinematics.from_urdf_xml(xml)
                except ValueError as e:
                    raise StartupError(f"the robot model on {topic} is unusable: {e}") from None
                log.info(f"robot model from {topic} ({len(xml)} characters of URDF, "
                         f"{kin.model.nframes} frames)")
        base = frame_name(p.base_frame)
        if not kin.model.existFrame(base):
            raise StartupError(f"base_frame {base!r} is not a link of the robot model")
        return kin

    def _wait_robot_description(self, timeout_s: float) -> str | None:
        """The URDF text on robot_description, or None after timeout_s (wall time: this runs
        before the node spins, so before any /clock)."""
        deadline = time.monotonic() + timeout_s
        while rclpy.ok(context=self.context):
            left = deadline - time.monotonic()
            if left <= 0.0:
                return None
            ok, msg = wait_for_message(String, self, names.ROBOT_DESCRIPTION, qos_profile=qos.latched(),
                                       time_to_wait=left)
            if ok and msg.data.strip():
                return msg.data
            if ok:
                time.sleep(POLL_S)      # an empty latched string: wait for a replacement
        return None

    # ------------------------------------------------------------------ inputs
    def _on_best(self, msg: BestGrasp) -> None:
        with self.best_lock:
            self.best = msg

    def _on_cloud(self, msg: PointCloud2) -> None:
        self.clouds.add(ns_from_stamp(msg.header.stamp), msg)

    def _on_joints(self, msg: JointState) -> None:
        if self.joints.add_msg(msg):
            self.motion.note_joint_state()

    def _on_stop(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        """Halts the motion of the run in progress (its own answer says where it stopped)."""
        res.success = self.busy.locked()
        if res.success:
            self.motion.stop_requested.set()
            res.message = "stopping: the run in progress halts its motion; its answer says where"
        else:
            res.message = "nothing to stop: no run in progress"
        self.get_logger().warn(f"{self.resolve_service_name(names.STOP)}: {res.message}")
        return res

    # ------------------------------------------------------------------ services and action
    # A run takes seconds: each request's work runs on a thread of its own (in_thread), so
    # the single executor thread goes on serving joint states, TF and the motion's goals.
    async def _on_start(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        progress = PickProgress(publish=lambda fb: self.events.stage("start", fb))
        outcome = await in_thread(self, lambda: self._pick_exclusive("start", PickOptions(), progress),
                                  "start")
        res.success, res.message = outcome.success, outcome.message
        return res

    def _on_pick_goal(self, goal: Pick.Goal) -> GoalResponse:
        if self.busy.locked():
            self.get_logger().warn(f"Pick goal rejected: {BUSY}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute_pick(self, goal_handle) -> Pick.Result:
        return await in_thread(self, lambda: self._run_pick_goal(goal_handle), "pick")

    def _run_pick_goal(self, goal_handle) -> Pick.Result:
        goal = goal_handle.request
        def publish(fb: Feedback) -> None:
            goal_handle.publish_feedback(feedback_msg(fb))
            self.events.stage("pick", fb)

        progress = PickProgress(publish=publish, cancel_requested=lambda: goal_handle.is_cancel_requested)
        outcome = self._pick_exclusive("pick", PickOptions(goal.candidate_policy, goal.detections), progress)
        if outcome.cancelled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif outcome.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return pick_result_msg(outcome, frame_name(self.params.world_frame))

    async def _on_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        return await in_thread(self, lambda: self._exclusive("reset", self.run_reset, res), "reset")

    async def _on_look(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        return await in_thread(self, lambda: self._exclusive("look", self.run_look, res), "look")

    def _pick_exclusive(self, request: str, options: PickOptions, progress: PickProgress) -> PickOutcome:
        """One pick (request "pick": the action's goal, "start": /grasp_run/start), under the
        busy rule of every run; its request and answer go out on grasp_run/events."""
        self.events.request(request, options.describe())
        own_run = self.busy.acquire(blocking=False)
        if not own_run:
            outcome = PickOutcome(False, BUSY)
        else:
            self.events.begin()
            self.motion.begin(progress)
            try:
                self._take_params()
                outcome = self.run_pick(options, progress)
            except Exception as e:  # the caller must get an answer, whatever went wrong
                self.get_logger().error(f"pick failed: {e!r}")
                outcome = PickOutcome(False, f"internal error: {e!r}", failed_stage=progress.stage)
            finally:
                self.motion.begin(PickProgress())
                self.busy.release()
        self.events.pick_answer(request, outcome, own_run)
        return outcome

    def _exclusive(self, what: str, run, res: Trigger.Response) -> Trigger.Response:
        """Runs one reset or look unless a run is in progress ('busy' at once); its answer
        goes in the node's log too (the caller may not print it), and on grasp_run/events."""
        self.events.request(what)
        if not self.busy.acquire(blocking=False):
            res.success, res.message = False, BUSY
            self.events.answer(what, res.success, res.message, own_run=False)
            return res
        self.events.begin()
        self.motion.begin(PickProgress())
        try:
            self._take_params()
            res.success, res.message = run()
        except Exception as e:  # a service must answer, whatever went wrong
            self.get_logger().error(f"{what} failed: {e!r}")
            res.success, res.message = False, f"internal error: {e!r}"
        finally:
            self.busy.release()
        # rclpy refuses two severities from one line of code (ValueError, which would kill
        # the spin): one call per severity.
        if res.success:
            self.get_logger().info(res.message)
        else:
            self.get_logger().warn(res.message)
        self.events.answer(what, res.success, res.message)
        return res

    # ------------------------------------------------------------------ parameters
    def _on_params(self, params: ExecutorParams) -> None:
        """A valid live set (ros2 param set): kept for the next run, so a run in progress
        keeps the values it started with."""
        self.next_params = params

    def _take_params(self) -> None:
        """At the start of a run: the latest live values, for the node and the planner
        (which reads them per run; the IK solver and robot model keep their startup ones)."""
        if self.next_params is not self.params:
            self.params = self.planner.params = self.next_params

    # ------------------------------------------------------------------ the pick
    def _await_tf(self, stamp_ns: int) -> None:
        """In TF mode, waits (TF_WAIT_S at most) until TF can place the buffered cloud
        nearest stamp_ns; the snapshot then gives the specific error if it still cannot."""
        found = self.clouds.nearest(stamp_ns)
        if self.tf is None or found is None:
            return
        try:
            self.tf.wait_lookup(self.tf_frames.world_frame, frame_name(found[1].header.frame_id), found[0],
                                TF_WAIT_S, self.params.cloud_stamp_tolerance_s)
        except TransformError:
            pass

    def run_pick(self, options: PickOptions, progress: PickProgress) -> PickOutcome:
        """Screens up to options.detections detections, then runs the chosen candidate."""
        problem = options.problem()
        if problem is not None:
            return PickOutcome(False, f"goal refused: {problem}")
        self.run_notes = []
        try:
            outcome = self._screen_and_run(options, progress)
        except Cancelled as c:
            outcome = self._cancelled(c)
        except StageFailed as e:     # before any motion: lost robot state, no clock
            outcome = PickOutcome(False, str(e), failed_stage=progress.stage)
        progress.finish()
        outcome.stage_durations_s = dict(progress.durations_s)
        outcome.elapsed_s = progress.elapsed_s
        outcome.detections_screened = progress.detection
        if outcome.selection is not None:
            outcome.message += f"\nstages: {progress.times_line()}"
        if outcome.success:      # one logger call per severity and line (rclpy's rule)
            self.get_logger().info(outcome.message)
        else:
            self.get_logger().warn(outcome.message)
        return outcome

    def _screen_and_run(self, options: PickOptions, progress: PickProgress) -> PickOutcome:
        reports, last_stamp = "", None
        for detection in range(1, options.detection_count + 1):
            progress.detection = detection
            progress.enter("SNAPSHOT")
            self.motion.require_live_state()
            best, why = self._detection(last_stamp)
            if best is None:
                return PickOutcome(False, reports + why, failed_stage="SNAPSHOT")
            last_stamp = ns_from_stamp(best.pose.header.stamp)
            screened = self._screen(best, options, progress)
            if isinstance(screened, str):        # the snapshot failed
                return PickOutcome(False, reports + screened, failed_stage="SNAPSHOT")
            snap, result = screened
            notes = "".join(n + "\n" for n in snap.notes)
            if result.selection is not None:
                return self._run_selection(result, reports + notes, last_stamp, progress)
            label = f"detection {detection}: " if options.detection_count > 1 else ""
            reports += f"{label}{notes}{result.report()}\n"
        return PickOutcome(False, reports.rstrip("\n"), failed_stage="SCREENING")

    def _detection(self, after_ns: int | None) -> tuple[BestGrasp | None, str]:
        """The latest BestGrasp; after_ns given: the first from a cloud newer than that."""
        def newest() -> BestGrasp | None:
            with self.best_lock:
                return copy.deepcopy(self.best)

        topic = self.resolve_topic_name(names.BEST_GRASP)
        if after_ns is None:
            best = newest()
            if best is None:
                return None, f"no BestGrasp received on {topic} yet"
            age_s = self.motion.now_s() - ns_from_stamp(best.pose.header.stamp) * 1e-9
            if age_s > self.params.max_grasp_age_s:
                return None, (f"the newest BestGrasp on {topic} is {age_s:.1f} s old (max_grasp_age_s "
                              f"{self.params.max_grasp_age_s:g}): is the detector running?")
            return best, ""
        newer = lambda: (b := newest()) is not None and ns_from_stamp(b.pose.header.stamp) > after_ns
        if self.motion.wait_for(newer, NEXT_DETECTION_WAIT_S):
            return newest(), ""
        return None, f"no BestGrasp from a newer cloud on {topic} within {NEXT_DETECTION_WAIT_S:g} s"

    def _screen(self, best: BestGrasp, options: PickOptions, progress: PickProgress):
        """Snapshot and screening of one detection: (snapshot, result), or why the snapshot
        failed."""
        stamp = ns_from_stamp(best.pose.header.stamp)
        self._await_tf(stamp)
        try:
            snap = take_snapshot(candidates_from_best(best), stamp, self.clouds, self.joints, self.kin,
                                 self.params.cloud_stamp_tolerance_s, self.tf_frames,
                                 self.params.allow_cloud_fallback)
        except SnapshotError as e:
            return str(e)
        self.events.frozen(stamp)
        for note in snap.notes:
            self.get_logger().warn(note)
        result = self.planner.select_candidate(snap, progress, options.max_candidates())
        if self.params.snapshot_dir:
            path = save_snapshot(Path(self.params.snapshot_dir) / f"snapshot_{stamp}.npz", snap, result, stamp)
            snap = replace(snap, notes=snap.notes + (f"snapshot saved to {path}",))
        for rec in result.records:
            self.get_logger().info(rec.line() + ("\n" + rec.width.table() if rec.width else ""))
        return snap, result

    def _run_selection(self, result: ScreeningResult, notes: str, stamp_ns: int,
                       progress: PickProgress) -> PickOutcome:
        sel = result.selection
        self.events.chose(sel)
        fusion_note = self.fusion.set(1)     # the pick may move objects: views go stale
        if fusion_note:
            self.run_notes.append(fusion_note)
        self.pub_path.publish(hand_path_markers(sel.tcp_paths(self.kin), frame_name(self.params.world_frame)))
        failed, why = self.run_sequence(sel, progress)
        notes += "".join(n + "\n" for n in self.run_notes)
        summary = (f"candidate #{sel.index} (score {sel.candidate.score:.3f}); width measured "
                   f"{sel.width_m * 1e3:.1f} mm vs network {sel.candidate.width_net_m * 1e3:.1f} mm; "
                   f"{sel.grip.describe()}")
        head = "picked and holding" if not failed else f"failed: {failed}: {why}"
        return PickOutcome(not failed, f"{notes}{head}\n{summary}\n{result.report()}", failed_stage=failed,
                           selection=sel, stamp_ns=stamp_ns)

    def _cancelled(self, c: Cancelled) -> PickOutcome:
        if c.stage in SCREENING_STAGES:
            how = "nothing moved"
        elif c.stopped_q is not None:
            tcp = self.kin.fk(c.stopped_q, TCP_FRAME)[:3, 3]
            how = (f"the arm stopped at {np.round(c.stopped_q, 3).tolist()} rad (grasp point at "
                   f"{np.round(tcp, 3).tolist()} m), the fingers as they were")
        else:
            how = "the gripper goal was cancelled, the fingers stay where they are"
        suffix = "" if c.stage in SCREENING_STAGES else f"; {self.resolve_service_name(names.RESET)} recovers"
        return PickOutcome(False, f"{c.how} during {c.stage}: {how}{suffix}", failed_stage=c.stage,
                           cancelled=True, stopped_q=c.stopped_q)

    def run_sequence(self, sel: Selection, progress: PickProgress) -> tuple[str, str]:
        """OPEN, PRE_GRASP, APPROACH, CLOSE, LIFT with the trajectories planned in screening,
        sent unchanged: ("", "") when all ran, else (the stage, why). CLOSE failing opens the
        gripper; a LIFT that cannot finish keeps holding."""
        stages = [("OPEN", self.open_gripper),
                  ("PRE_GRASP", lambda: self.motion.run_arm(sel.pre_grasp)),
                  ("APPROACH", lambda: self.motion.run_arm(sel.approach)),
                  ("CLOSE", lambda: self.close_on(sel)),
                  ("LIFT", lambda: self.lift_holding(sel))]
        for name, action in stages:
            progress.enter(name)
            self.get_logger().info(f"{name} ...")
            try:
                action()
            except StageFailed as e:
                if name == "CLOSE":
                    self.release_best_effort()
                return name, f"{e}" + (" (gripper opened)" if name == "CLOSE" else "")
        self.get_logger().info("HOLD: lifted, gripper closed, staying put")
        return "", ""

    def close_on(self, sel: Selection) -> None:
        """Presses past the expected contact at the force limit; fails unless the fingers
        stop at the object, or, with grip_accept_wider, both press on a wider one (grip.py).
        Sets self.holding, what the check after LIFT compares with."""
        before = float(self.motion.measured().fingers.sum())
        end = self.motion.move_gripper(2 * sel.grip.command_m, self.params.max_effort_n, self._gripper_timeout_s())
        if end.stalled and before - end.position < FINGERS_MOVED_M:
            raise StageFailed(unmoved_fingers_why(end.position, sel.grip, self.params))
        fingers = self.motion.state_after_now().fingers
        self.holding = sel.grip
        why = judge_grip(fingers, sel.grip, self.params)
        if why is None:
            return
        wider = held_wider(fingers, sel.grip, self.params)
        if wider is None or not self.params.grip_accept_wider:
            raise StageFailed(why)
        self.holding = wider
        note = (f"WARNING: CLOSE: the fingers stopped at {2 * wider.contact_m * 1e3:.1f} mm, "
                f"wider than the measured {2 * sel.grip.contact_m * 1e3:.1f} mm, both pressing "
                "on it: lifting it as an object wider than measured")
        self.get_logger().warn(note)
        self.run_notes.append(note)

    def lift_holding(self, sel: Selection) -> None:
        """LIFT, then the same finger check against what CLOSE held on: an object that
        slipped out lets them close."""
        try:
            self.motion.run_arm(sel.lift)
        except StageFailed as e:
            raise StageFailed(f"{e} (still holding)") from None
        why = judge_grip(self.motion.measured().fingers, self.holding, self.params)
        if why is not None:
            raise StageFailed("lifted, but " + why)

    def release_best_effort(self) -> None:
        try:
            self.open_gripper()
        except StageFailed as e:
            self.get_logger().error(f"could not open the gripper after CLOSE failed: {e}")

    def _gripper_timeout_s(self) -> float:
        return GRIPPER_MOVE_S + self.params.gripper_timeout_s

    def open_gripper(self) -> None:
        end = self.motion.move_gripper(2 * FINGER_MAX_M, OPEN_EFFORT_N, self._gripper_timeout_s())
        if not end.reached_goal and not is_open(end.position, self.params):
            raise StageFailed(f"the gripper stopped at {end.position * 1e3:.1f} mm, short of open "
                              f"({2 * FINGER_MAX_M * 1e3:.0f} mm): something is between the fingers")

    # ------------------------------------------------------------------ reset
    def run_reset(self) -> tuple[bool, str]:
        fusion_note = self.fusion.set(1)
        try:
            self.motion.require_live_state()
        except StageFailed as e:
            return False, f"reset: {e}"
        try:
            self.open_gripper()
        except StageFailed as e:
            return False, f"reset: could not open the gripper: {e}"
        self.next_look = 0
        ok, how = self.move_arm_to(self.kin.config.observation_q, "the observation pose")
        return ok, "reset: " + ("gripper open, " if ok else "") + how + _line(fusion_note)

    def run_look(self) -> tuple[bool, str]:
        """The next look-around pose (config/robot.yaml), in turn: a view from elsewhere for a
        detector that finds nothing from here."""
        looks = self.kin.config.look_around_q
        if len(looks) == 0:
            return False, "look: config/robot.yaml lists no look_around_q"
        k = self.next_look % len(looks)
        fusing, fusion_note = "", ""
        if self.next_look == 0 and self.params.look_fuse_views > 1:
            fusion_note = self.fusion.set(self.params.look_fuse_views)
            if not fusion_note:
                fusing = f"; the detector fuses the last {self.fusion.views} views from here on"
        self.next_look += 1
        ok, how = self.move_arm_to(looks[k], f"look-around pose {k + 1} of {len(looks)}")
        return ok, "look: " + how + fusing + _line(fusion_note)

    def move_arm_to(self, q_goal: np.ndarray, name: str) -> tuple[bool, str]:
        """A collision-checked free motion to q_goal (planned on the latest cloud), run."""
        try:
            self.motion.require_live_state()
        except StageFailed as e:
            return False, str(e)
        q_now = self.motion.measured().q
        if np.abs(q_now - q_goal).max() <= self.params.goal_tolerance_rad:
            return True, f"already at {name}"
        cloud_world, note = self._latest_cloud_world()
        traj, why = self.planner.plan_to_joint_goal(cloud_world, q_now, q_goal, RESET_SELF_MARGIN_M)
        if traj is None:
            return False, f"no collision-free motion to {name}: {why}{note}"
        try:
            self.motion.run_arm(traj)
        except StageFailed as e:
            return False, f"{e}{note}"
        except Cancelled as c:
            return False, f"{c.how}: the arm stopped at {np.round(c.stopped_q, 3).tolist()} rad"
        return True, f"at {name} ({traj.duration_s:.1f} s){note}"

    def _latest_cloud_world(self) -> tuple[np.ndarray, str]:
        latest = self.clouds.latest()
        if latest is None:
            return np.zeros((0, 3)), " (no cloud: planned against the table only)"
        try:
            cloud, _ = cloud_in_world(latest[1], latest[0], self.joints, self.kin,
                                      self.params.cloud_stamp_tolerance_s, self.tf_frames)
        except SnapshotError as e:
            return np.zeros((0, 3)), f" ({e}: planned against the table only)"
        return cloud, ""


def _line(note: str) -> str:
    """A note as a line of its own after an answer, or nothing."""
    return f"\n{note}" if note else ""


def main(argv: list[str] | None = None) -> int:
    return run_node(ExecutorNode, argv, name=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
