"""Executor parameters: one frozen dataclass (ros_common.params), as in
config/grasp_run_params.yaml.

Units are in the names (m, rad, s, N) or given as `unit`. Live parameters are those the
planner and the node read afresh for each run (width scan, grasp geometry, grip, screening,
free-motion search, Cartesian lines, timing, execution tolerances): a `ros2 param set`
applies from the next /grasp_run/start, /reset or /look. The rest is built into the IK
solver, the robot's collision model or the input buffers at startup.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ros_common.params import load_yaml_params, param

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parents[1] / "config" / "grasp_run_params.yaml"

_POS = {"low": 0.0, "low_open": True}     # > 0
_NONNEG = {"low": 0.0}                    # >= 0
_FRACTION = {"low": 0.0, "low_open": True, "high": 1.0}
# "tf": a cloud's pose from /tf and /tf_static; "fk": by forward kinematics of the joint state
FRAME_SOURCES = ("tf", "fk")


@dataclass(frozen=True)
class ExecutorParams:
    """Every tunable of the executor."""

    # Width scan: balls of radius r_min .. r_max in r_step around the contact point; a
    # plateau is two successive steps growing <= width_plateau_tol; its start is the width.
    width_scan_r_min: float = param(0.015, "width scan: smallest ball radius", unit="m",
                                    **_POS, live=True)
    width_scan_r_max: float = param(0.080, "width scan: largest ball radius", unit="m",
                                    **_POS, live=True)
    width_scan_r_step: float = param(0.005, "width scan: radius step", unit="m", **_POS,
                                     live=True)
    width_plateau_tol: float = param(0.05, "width scan: a step growing the span by at most this "
                                     "fraction is on the plateau", unit="relative", **_NONNEG,
                                     live=True)
    width_min_points: int = param(10, "width scan: a ball with fewer cloud points does not "
                                  "count", unit="points", low=1, live=True)
    width_pads_tol_m: float = param(0.012, "refused when the finger pads' 20 mm band sees less "
                                    "than the width minus this", **_NONNEG, live=True)
    centre_on_width: bool = param(True, "move each grasp along its closing axis to the middle "
                                  "of its measured width before planning, so both fingers "
                                  "meet the object together", live=True)
    # Grasp geometry: fingertips at contact + approach * depth.
    default_depth_m: float = param(0.02, "grasp depth when a candidate carries no usable depth",
                                   **_NONNEG, live=True)
    descend_gap_m: float = param(0.0, "stop this much short of the nominal fingertip depth",
                                 **_NONNEG, live=True)
    depth_backoff_step_m: float = param(0.01, "approach blocked: retry this much shallower",
                                        **_POS, live=True)
    # 2 mm: the fingers' collision meshes reach about 7 mm past the fingertip point, so on
    # a 10 mm plate a 5 mm grasp meets the table while the pads still cover its edge at 2 mm
    # (flat objects picked: 23 -> 26 of 30, docs/results.md).
    min_depth_m: float = param(0.002, "shallowest grasp depth of those retries", **_NONNEG,
                               live=True)
    tilt_step_deg: float = param(15.0, "approach still blocked at min_depth_m: retry with the "
                                 "approach turned this much towards straight down about the "
                                 "closing axis, up to vertical; 0 = off", unit="deg", **_NONNEG,
                                 live=True)
    # A plate under ~10 mm: at min_depth_m the fingers, which reach ~7 mm past the fingertip
    # point, still end within hand_table_clearance_m of the table (table_rise.py).
    table_rise_max_m: float = param(0.006, "fingers still at the table at min_depth_m: retry "
                                    "with the hand raised along its approach until they clear "
                                    "it, by at most this; 0 = off", **_NONNEG, live=True)
    table_rise_min_cover_m: float = param(0.004, "that raised grasp is kept only while the "
                                          "finger pads still reach this far below the object's "
                                          "top seen between them", **_POS, live=True)
    approach_dist_m: float = param(0.07, "hover pose = grasp pose backed off this far along "
                                   "the approach", **_NONNEG, live=True)
    lift_height_m: float = param(0.10, "lift = grasp pose + this along world +z", **_NONNEG,
                                 live=True)
    # Gripper (grip.py): command past the contact at w/2, judge where the fingers stop.
    grip_squeeze_m: float = param(0.010, "each finger is commanded this far past the contact, "
                                  "so it presses at the force limit", **_NONNEG, live=True)
    grip_reach_tolerance_m: float = param(0.002, "an opening this close to the command: nothing "
                                          "stopped the fingers", **_NONNEG, live=True)
    grip_tolerance_outer_m: float = param(0.008, "an opening this much wider than the measured "
                                          "width: blocked early", **_NONNEG, live=True)
    grip_accept_wider: bool = param(True, "both fingers pressing on an object wider than "
                                    "measured: lift it (false: refuse as blocked early)",
                                    live=True)
    max_effort_n: float = param(20.0, "grip force limit: the close's GripperCommand max_effort",
                                **_POS, live=True)
    # Candidate screening.
    max_candidates: int = param(10, "candidates screened per run, in score order", low=1,
                                live=True)
    # IK (built at startup).
    ik_random_seeds: int = param(6, "extra random IK restarts when the seeded branches fail",
                                 low=0)
    ik_max_iter: int = param(150, "IK iterations per seed", low=1)
    ik_pos_tol_m: float = param(1e-4, "IK position tolerance", **_POS)
    ik_rot_tol_rad: float = param(1e-3, "IK rotation tolerance", **_POS)
    ik_damping: float = param(1e-3, "IK damped least squares: damping", unit="dimensionless",
                              **_NONNEG)
    joint_limit_margin_rad: float = param(0.01, "IK and planning stay this far inside the "
                                          "datasheet joint limits", **_NONNEG)
    ik_rng_seed: int = param(7, "seed of the random IK restarts: the same snapshot plans the "
                             "same", low=0)
    # Collision world (the robot model's table is built at startup).
    collision_voxel_m: float = param(0.005, "octree resolution of the snapshot cloud", **_POS)
    table_z_m: float = param(0.20, "table top: a box below this plane")
    table_clearance_m: float = param(0.005, "cloud points this close above the table are the "
                                     "table", **_NONNEG)
    hand_table_clearance_m: float = param(0.001, "the hand and fingers stay this far above "
                                          "the table in every planned pose", **_NONNEG)
    # Free motion (OMPL RRTConnect in joint space).
    free_plan_timeout_s: float = param(1.0, "RRTConnect time budget", **_POS, live=True)
    free_plan_check_step_rad: float = param(0.05, "collision check step while RRTConnect "
                                            "explores", **_POS, live=True)
    free_plan_retry_step_rad: float = param(0.02, "finer check step of the second try, when "
                                            "the first fails", **_POS, live=True)
    free_plan_verify_step_m: float = param(0.02, "most robot motion between checks of the "
                                           "returned path (built into the robot model)", **_POS)
    free_plan_escape_m: float = param(0.2, "robot motion from an end that is close to "
                                      "something in which the path may pass close too",
                                      **_NONNEG, live=True)
    # Cartesian lines (APPROACH, LIFT).
    cartesian_step_m: float = param(0.005, "waypoint spacing of the Cartesian lines", **_POS,
                                    live=True)
    max_joint_jump_rad: float = param(0.1, "most joint motion between successive waypoints",
                                      **_POS, live=True)
    # Time parameterisation (Ruckig), limits as fractions of the datasheet's.
    velocity_scale: float = param(0.3, "fraction of the datasheet velocity limits",
                                  unit="fraction", **_FRACTION, live=True)
    acceleration_scale: float = param(0.3, "fraction of the datasheet acceleration limits",
                                      unit="fraction", **_FRACTION, live=True)
    jerk_scale: float = param(0.3, "fraction of the datasheet jerk limits", unit="fraction",
                              **_FRACTION, live=True)
    traj_dt_s: float = param(0.02, "sample spacing of the sent trajectories", **_POS, live=True)
    # Execution (node).
    start_tolerance_rad: float = param(0.03, "measured state vs a segment's first point before "
                                       "sending it", **_POS, live=True)
    goal_tolerance_rad: float = param(0.01, "measured state vs its last point to call it done",
                                      **_POS, live=True)
    segment_timeout_margin_s: float = param(3.0, "a segment may take this much longer than "
                                            "its duration", **_NONNEG, live=True)
    gripper_timeout_s: float = param(3.0, "a gripper goal may take this much longer than the "
                                     "hand's full travel and stall window", **_NONNEG, live=True)
    max_grasp_age_s: float = param(5.0, "a BestGrasp older than this (node time: sim time under "
                                   "use_sim_time) is refused: a few detector periods", **_POS,
                                   live=True)
    allow_cloud_fallback: bool = param(False, "screen a BestGrasp whose own cloud is no longer "
                                       "buffered against the latest cloud instead of refusing "
                                       "it (mixes a grasp with another view; warned each time)",
                                       live=True)
    joint_state_timeout_s: float = param(1.0, "no joint state for this long (wall time) during "
                                         "a run: the robot driver or sim stopped; the run is "
                                         "abandoned", **_POS, live=True)
    cloud_buffer_size: int = param(10, "recent clouds kept to find the one a BestGrasp came "
                                   "from", unit="clouds", low=1)
    cloud_stamp_tolerance_s: float = param(0.0015, "stamps this close match: a BestGrasp's "
                                           "and its cloud's, the cloud's and its joint "
                                           "state's", **_NONNEG, live=True)
    joint_state_buffer_s: float = param(5.0, "joint-state history kept to look up a cloud's "
                                        "stamp", **_POS)
    # View fusion during a look-around (grasp_run.view_fusion).
    look_fuse_views: int = param(3, "the detector's fuse_views from the first /grasp_run/look "
                                 "after a reset until the next pick moves the arm or the arm "
                                 "resets; 1 = views are never fused", low=1, live=True)
    detector_node: str = param("graspnet_detector", "the detector node whose fuse_views the "
                               "look-around sets (relative names resolve in this node's "
                               "namespace)")
    # Frames and the robot model (read at startup).
    frame_source: str = param("tf", "where the pose of a cloud's frame comes from: tf (/tf and "
                              "/tf_static at the cloud's stamp) or fk (forward kinematics of the "
                              "joint state at its stamp)", choices=FRAME_SOURCES)
    world_frame: str = param("world", "frame the clouds are brought into and the BestGrasp poses "
                             "are read in")
    base_frame: str = param("panda_link0", "the robot model's root link: planning takes it at "
                            "world_frame")
    urdf_path: str = param("", "URDF file of the robot model; empty = the URDF text on "
                           "robot_description")
    robot_description_timeout_s: float = param(10.0, "how long startup waits for "
                                               "robot_description before it falls back to the "
                                               "package's own URDF", **_NONNEG)
    # Replayable snapshots: each /grasp_run/start writes snapshot_<stamp>.npz here.
    snapshot_dir: str = param("", "each /grasp_run/start saves its snapshot and decisions to "
                              "<snapshot_dir>/snapshot_<stamp>.npz; empty = off", live=True)

    def validate(self) -> dict[str, str]:
        """Cross-field checks (ros_common.params.from_values calls it)."""
        problems = {}
        if self.width_scan_r_max <= self.width_scan_r_min:
            problems["width_scan_r_max"] = (f"must be > width_scan_r_min ({self.width_scan_r_min}), "
                                            f"got {self.width_scan_r_max}")
        for name in ("world_frame", "base_frame"):
            frame = getattr(self, name)
            if not frame.strip("/ ") or frame != frame.strip():
                problems[name] = f"must be a frame name (no surrounding blanks), got {frame!r}"
        return problems

    def with_overrides(self, **kwargs: Any) -> ExecutorParams:
        return replace(self, **kwargs)


def load_params(path: str | Path | None = None) -> ExecutorParams:
    """Reads and validates the `/**: ros__parameters` block of a ROS parameter file
    (default config/grasp_run_params.yaml); raises ros_common.params.ParameterError."""
    return load_yaml_params(ExecutorParams, path or DEFAULT_PARAMS_FILE)
