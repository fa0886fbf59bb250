"""The whole pick stack as processes (sim, detector, executor) and one judged pick attempt.

Used by scripts/demo.py and benchmarks/bench_clutter.py. Ground truth (/sim/*) is read
here to judge and to tidy the table between attempts, never by the detector or executor.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from grasp_harness.probe import NodeNotReady, RosProbe, wait_ready
from grasp_harness.processes import NodeProcess, claim_domain_id, group_members, ros_environment, wait_log
from ros_common import names
from ros_common.qos import latched
from ros_common.stamps import ns_from_stamp

LIFT_MIN_M = 0.05   # success: the object rose at least this much ...
HOLD_S = 2.0        # ... and is still up this long after the executor reported
# Fresh detections screened per pick before a refusal (no feasible candidate) counts.
DEFAULT_DETECTIONS = 3
# The detector publishes at 1 Hz: this long without a grasp is ~20 clouds of one view
# decoding nothing. Then the camera looks from each look-around pose in turn (robot.yaml).
GRASP_WAIT_S = 20.0
DEFAULT_LOOKS = 3


@dataclass
class StackOptions:
    world: str = "pick_place"
    seed: int = 0
    objects: int | None = None         # clutter object count
    arrangement: str = "packed"        # clutter: packed | pile
    gui: bool = False
    checkpoint: str | None = None
    random_weights: bool = False       # orchestration smoke tests only
    real_time_factor: float = 1.0
    detector_params: tuple[str, ...] = ()   # "name:=value" over config/graspnet_params.yaml
    executor_params: tuple[str, ...] = ()   # "name:=value" over config/grasp_run_params.yaml
    domain: int | None = None          # ROS_DOMAIN_ID; None: a free one of 100..199
    namespace: str = ""                # every node (and the probe) in this namespace
    remaps: tuple[str, ...] = ()       # "old:=new" name remappings given to every node
    discovery: str = "LOCALHOST"       # ROS_AUTOMATIC_DISCOVERY_RANGE; SUBNET: seen on the network
    record: bool = True                # a rosbag2 MCAP recording of the run in <out_dir>/recording
    recorder_params: tuple[str, ...] = ()   # "name:=value" for the recorder (grasp_view.recorder_node)
    view_port: int | None = None       # the browser view (grasp_view.viewer_node) on this port; None: none


@dataclass
class Attempt:
    """One judged pick: what the executor said and what ground truth shows."""

    success: bool
    stage: str                  # "picked", or where it failed: no_grasp, screening, a run stage, ground_truth
    message: str
    object_name: str | None = None
    seconds: float = 0.0
    pictures: list[Path] = field(default_factory=list)
    detections: int = 1         # fresh detections screened for it (pick(): refusals retried)


def node_commands(opts: StackOptions, snapshot_dir: Path) -> dict[str, list[str]]:
    sim = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
           "-p", f"world:={opts.world}", "-p", f"seed:={opts.seed}",
           "-p", f"gui:={'true' if opts.gui else 'false'}",
           "-p", f"real_time_factor:={opts.real_time_factor}",
           "-p", f"clutter_arrangement:={opts.arrangement}"]
    if opts.objects:
        sim += ["-p", f"clutter_num_objects:={opts.objects}"]
    detector = ["-m", "graspnet_ros.detector_node", "--ros-args",
                "--params-file", "config/graspnet_params.yaml", "-p", "use_sim_time:=true"]
    if opts.checkpoint:
        detector += ["-p", f"checkpoint_path:={opts.checkpoint}"]
    if opts.random_weights:
        detector += ["-p", "allow_random_weights:=true"]
    detector += _overrides(opts.detector_params)
    executor = ["-m", "grasp_run.executor_node", "--ros-args",
                "--params-file", "config/grasp_run_params.yaml", "-p", "use_sim_time:=true",
                "-p", f"snapshot_dir:={snapshot_dir}"]
    executor += _overrides(opts.executor_params)
    names_args = [a for rule in opts.remaps for a in ("-r", rule)]
    if opts.namespace:
        names_args += ["-r", f"__ns:={opts.namespace}"]
    return {name: argv + names_args for name, argv in
            {"panda_sim": sim, "detector": detector, "executor": executor}.items()}


def _overrides(params: tuple[str, ...]) -> list[str]:
    """["-p", "name:=value", ...]: after --params-file, so they win over the file."""
    return [a for param in params for a in ("-p", param)]


RECORDING_DIR = "recording"   # the bag directory under the stack's out_dir


def recording_dir(out_dir: Path) -> Path:
    """Where a stack in out_dir records: <out_dir>/recording, or recording_2, ... when an
    earlier run into the same folder left one (a bag is never overwritten)."""
    first = Path(out_dir) / RECORDING_DIR
    return next(p for k in range(1, 10_000)
                if not (p := first if k == 1 else first.with_name(f"{RECORDING_DIR}_{k}")).exists())


def recorder_command(opts: StackOptions, bag_dir: Path) -> list[str]:
    """The recorder's command (grasp_view.recorder_node): kept apart from node_commands,
    whose three nodes are the launch file's table."""
    argv = ["-m", "grasp_view.recorder_node", "--ros-args", "--params-file", "config/recorder_params.yaml",
            "-p", "use_sim_time:=true",
            "-p", f"output:={Path(bag_dir).resolve()}"]
    argv += [a for rule in opts.recorder_params for a in ("-p", rule)]
    argv += [a for rule in opts.remaps for a in ("-r", rule)]
    return argv + (["-r", f"__ns:={opts.namespace}"] if opts.namespace else [])


def viewer_command(opts: StackOptions) -> list[str]:
    """The browser view's command (grasp_view.viewer_node), like the recorder's kept apart."""
    argv = ["-m", "grasp_view.viewer_node", "--ros-args", "--params-file", "config/viewer_params.yaml",
            "-p", f"port:={opts.view_port}"]
    argv += [a for rule in opts.remaps for a in ("-r", rule)]
    return argv + (["-r", f"__ns:={opts.namespace}"] if opts.namespace else [])


def failed_stage(message: str) -> str:
    """The stage named by a /grasp_run/start answer that failed."""
    if message.startswith("no feasible candidate") or "\nno feasible candidate" in message:
        return "screening"
    m = re.search(r"failed: ([A-Z_]+):", message)
    return m.group(1).lower() if m else "executor"


class PickStack:
    """Owns the node processes (the three, and the recorder unless opts.record is off) and a
    client probe, in a ROS domain of their own."""

    READY = {"recorder": (None, "recorder/get_parameters"),
             "panda_sim": (names.JOINT_STATES, names.SIM_RESET),
             "detector": (names.BEST_GRASP, None),
             "executor": (None, names.START),
             "viewer": (None, "grasp_viewer/get_parameters")}

    def __init__(self, opts: StackOptions, out_dir: Path):
        self.opts, self.out_dir = opts, Path(out_dir)
        self.snapshot_dir = self.out_dir / "snapshots"
        self.domain, self._domain_lock = claim_domain_id(domain=opts.domain)
        os.environ.update(ros_environment(self.domain, self.opts.discovery))
        self.recording = recording_dir(self.out_dir) if opts.record else None
        # The recorder first, so it is stopped last (stop() goes in reverse) and sees the end.
        commands = ({"recorder": recorder_command(opts, self.recording)} if self.recording else {})
        commands.update(node_commands(opts, self.snapshot_dir))
        if opts.view_port is not None:
            commands["viewer"] = viewer_command(opts)
        self.nodes = {name: NodeProcess(name, argv, self.out_dir / f"{name}.log", dict(os.environ))
                      for name, argv in commands.items()}
        self.ros: RosProbe | None = None

    def start(self, say=print) -> None:
        self.ros = RosProbe("pick_stack", self.opts.namespace)
        for name, node in self.nodes.items():
            t0 = time.monotonic()
            node.start()
            topic, service = self.READY[name]
            wait_ready(node, self.ros, topic, service, timeout_s=180.0)
            say(f"  started {name:<10} pid {node.pid}  ({time.monotonic() - t0:.1f} s, "
                f"log {node.log_path})")
        self._wait_arm_ready()

    def viewer_url(self) -> str | None:
        """The page the viewer serves (it logs it once ready), or None without a viewer."""
        if "viewer" not in self.nodes:
            return None
        line = wait_log(self.nodes["viewer"], r"viewer: open http://", 30.0)
        return line.split("viewer: open ", 1)[1].strip()

    def _wait_arm_ready(self, timeout_s: float = 60.0) -> None:
        """Resets the arm until the executor can: it serves /grasp_run/start before its
        subscriptions have matched the sim, and a start then fails on "no /joint_states"
        (seen once in 50 sim rounds, on a busy machine)."""
        deadline = time.monotonic() + timeout_s
        while True:
            ok, message = self.reset_arm()
            if ok:
                return
            if time.monotonic() > deadline:
                raise NodeNotReady(f"executor: no successful reset within {timeout_s:.0f} s: {message}")
            time.sleep(0.5)

    def stop(self) -> list[str]:
        """Stops every node group; returns the names of any that left a process behind."""
        if self.ros is not None:
            self.ros.shutdown()
            self.ros = None
        left = []
        for name, node in reversed(list(self.nodes.items())):
            if node.proc is None:  # never started
                continue
            node.stop()
            if group_members(node.pgid):
                left.append(name)
        return left

    # -------------------------------------------------------------- ground truth
    def objects(self):
        from grasp_interfaces.msg import SimObjects
        return self.ros.wait_for_message(SimObjects, names.SIM_OBJECTS, 20.0, latched()).objects

    def reset_scene(self, world: str, arrangement: str = "packed", num_objects: int = 0,
                    seed: int = 0, families: str = "") -> None:
        """families: a worlds/<name>.yaml object-family list ("" = the sim's parameter)."""
        from grasp_interfaces.srv import ResetScene
        req = ResetScene.Request(world=world, arrangement=arrangement,
                                 num_objects=num_objects, seed=seed, families=families)
        res = self.ros.call(ResetScene, names.SIM_RESET, req, 120.0)
        if not res.success:
            raise RuntimeError(f"/sim/reset failed: {res.message}")

    def remove(self, name: str) -> None:
        from grasp_interfaces.srv import RemoveObject
        self.ros.call(RemoveObject, names.SIM_REMOVE_OBJECT, RemoveObject.Request(name=name), 30.0)

    def reset_arm(self) -> tuple[bool, str]:
        from std_srvs.srv import Trigger
        res = self.ros.call(Trigger, names.RESET, timeout_s=300.0)
        return res.success, res.message

    # -------------------------------------------------------------- one attempt
    def attempt(self, grasp_timeout_s: float = GRASP_WAIT_S, pictures_stem: str | None = None,
                looks: int = 0) -> Attempt:
        """Waits for a grasp from a cloud taken now (fresh_grasp), starts the executor, judges
        by ground truth."""
        from std_srvs.srv import Trigger

        t0 = time.monotonic()
        z0 = {o.name: o.pose.position.z for o in self.objects()}
        why = self.fresh_grasp(grasp_timeout_s, looks)
        if why is not None:
            return Attempt(False, "no_grasp", why, seconds=time.monotonic() - t0)
        result = self.ros.call(Trigger, names.START, timeout_s=600.0)
        pictures = self._draw(pictures_stem) if pictures_stem else []
        if not result.success:
            return Attempt(False, failed_stage(result.message), result.message,
                           seconds=time.monotonic() - t0, pictures=pictures)
        lifted = self._lifted(z0)
        time.sleep(HOLD_S)
        held = self._lifted(z0)
        seconds = time.monotonic() - t0
        if not held or lifted != held:
            return Attempt(False, "ground_truth", result.message + (
                f"\nground truth: nothing lifted >= {LIFT_MIN_M * 100:.0f} cm and held "
                f"{HOLD_S:.0f} s (lifted: {sorted(lifted)}, held: {sorted(held)})"),
                seconds=seconds, pictures=pictures)
        return Attempt(True, "picked", result.message, sorted(held)[0], seconds, pictures)

    def fresh_grasp(self, timeout_s: float, looks: int) -> str | None:
        """None once a BestGrasp from a cloud taken after this call has arrived, else why not.
        With none within timeout_s, /grasp_run/look moves the camera to the next look-around
        pose and the wait starts again there, up to `looks` times."""
        from grasp_interfaces.msg import BestGrasp
        from rosgraph_msgs.msg import Clock

        where = ["the pose the arm was in"]
        for view in range(looks + 1):
            if view:
                ok, how = self.look()
                if not ok:
                    where.append(f"(then {how})")
                    break
                where.append(how.removeprefix("look: at "))
            t_ref = ns_from_stamp(self.ros.wait_for_message(Clock, names.CLOCK, 20.0).clock)
            try:
                self.ros.wait_for_message(BestGrasp, names.BEST_GRASP, timeout_s, latched(),
                                          predicate=lambda m: ns_from_stamp(m.pose.header.stamp) > t_ref)
                return None
            except TimeoutError:
                continue
        log = self.nodes["detector"].log_path
        said = last_line_with(log, "no grasp for the cloud")
        return (f"no grasp from a fresh cloud within {timeout_s:.0f} s at each of: "
                f"{'; '.join(where)} (see {log})"
                + (f"\nthe detector's last reason: {said.split(']: ', 1)[-1]}" if said else ""))

    def look(self) -> tuple[bool, str]:
        from std_srvs.srv import Trigger
        res = self.ros.call(Trigger, names.LOOK, timeout_s=300.0)
        return res.success, res.message

    def pick(self, detections: int, pictures_stem: str | None = None,
             on_attempt: Callable[[int, Attempt], None] | None = None,
             grasp_timeout_s: float = GRASP_WAIT_S, looks: int = DEFAULT_LOOKS) -> Attempt:
        """attempt(), screened again on the next fresh detection (new cloud, new point
        sampling) while screening refuses every candidate, up to `detections` in all: a
        refusal moved nothing. With no grasp at all, `looks` look-around views are tried
        (fresh_grasp). The result's seconds count every detection waited for."""
        seconds = 0.0
        for k in range(1, detections + 1):
            stem = pictures_stem and pictures_stem + (f"_detection{k}" if k > 1 else "")
            att = self.attempt(grasp_timeout_s, pictures_stem=stem, looks=looks)
            seconds += att.seconds
            if on_attempt is not None:
                on_attempt(k, att)
            if att.stage != "screening":
                break
        return replace(att, seconds=seconds, detections=k)

    def _lifted(self, z0: dict[str, float]) -> set[str]:
        return {o.name for o in self.objects()
                if o.name in z0 and o.pose.position.z - z0[o.name] >= LIFT_MIN_M}

    def _draw(self, stem: str) -> list[Path]:
        """Pictures of what the executor just screened, from the snapshot it saved."""
        from grasp_harness.run_pictures import render_run_pictures
        from grasp_run.snapshot_file import load_snapshot

        saved = sorted(self.snapshot_dir.glob("snapshot_*.npz"), key=lambda p: p.stat().st_mtime)
        if not saved:
            return []
        snap, decisions = load_snapshot(saved[-1])
        return [*render_run_pictures(snap, decisions, self.out_dir, stem), saved[-1]]


def last_line_with(path: Path, needle: str, tail_bytes: int = 256_000) -> str | None:
    """The last line of a log's final tail_bytes that contains needle, or None."""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - tail_bytes))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    return next((ln for ln in reversed(lines) if needle in ln), None)
