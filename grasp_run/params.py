"""Executor parameters: one frozen dataclass, loaded from config/grasp_run_params.yaml or ROS."""

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parents[1] / "config" / "grasp_run_params.yaml"


@dataclass(frozen=True)
class ExecutorParams:
    """Every tunable of the executor; units are in the names (m, rad, s, N)."""

    # Width scan (§5-2): radius sweep and plateau tolerance (relative).
    width_scan_r_min: float = 0.015
    width_scan_r_max: float = 0.080
    width_scan_r_step: float = 0.005
    width_plateau_tol: float = 0.05
    width_min_points: int = 10
    width_pads_tol_m: float = 0.012      # the pads' 20 mm band must see the width within this
    # Grasp geometry (§5-4 prepare).
    default_depth_m: float = 0.02        # used when a candidate carries no usable depth
    descend_gap_m: float = 0.0           # stop this much short of the nominal fingertip depth
    depth_backoff_step_m: float = 0.01   # approach blocked: retry this much shallower ...
    min_depth_m: float = 0.005           # ... ending at this depth
    approach_dist_m: float = 0.07        # hover = grasp pose backed off along the approach
    lift_height_m: float = 0.10          # lift = grasp pose + this in world +z
    # Gripper (grip.py): command past the contact at w/2, judge where the fingers stop.
    grip_squeeze_m: float = 0.010        # per finger past the contact: presses at the force limit
    grip_reach_tolerance_m: float = 0.002   # opening this close to the command: nothing stopped them
    grip_tolerance_outer_m: float = 0.008   # opening this much wider than measured: blocked early
    grip_settle_s: float = 0.4           # fingers still this long (sim s) after the close motion: judged
    grip_accept_wider: bool = True       # both fingers pressing, wider than measured: lift (grip.held_wider)
    max_effort_n: float = 20.0
    # Candidate screening.
    max_candidates: int = 10
    # IK.
    ik_random_seeds: int = 6
    ik_max_iter: int = 150
    ik_pos_tol_m: float = 1e-4
    ik_rot_tol_rad: float = 1e-3
    ik_damping: float = 1e-3
    joint_limit_margin_rad: float = 0.01
    ik_rng_seed: int = 7                 # deterministic seeds: the same snapshot plans the same
    # Collision world.
    collision_voxel_m: float = 0.005
    table_z_m: float = 0.20
    table_clearance_m: float = 0.005     # cloud points this close above the table are the table
    # Free motion (OMPL).
    free_plan_timeout_s: float = 1.0
    free_plan_check_step_rad: float = 0.05     # while RRTConnect explores
    free_plan_retry_step_rad: float = 0.02     # RRTConnect's second try, when the first fails
    free_plan_verify_step_m: float = 0.02      # most robot motion between checks of the path
    free_plan_escape_m: float = 0.2            # near an end close to something, closeness is allowed
    # Cartesian lines.
    cartesian_step_m: float = 0.005
    max_joint_jump_rad: float = 0.1
    # Time parameterisation (Ruckig), limits as fractions of the datasheet's.
    velocity_scale: float = 0.3
    acceleration_scale: float = 0.3
    jerk_scale: float = 0.3
    traj_dt_s: float = 0.02
    # Execution (node).
    start_tolerance_rad: float = 0.03
    goal_tolerance_rad: float = 0.01
    segment_timeout_margin_s: float = 3.0
    gripper_timeout_s: float = 3.0
    gripper_goal_tolerance_m: float = 0.002
    cloud_buffer_size: int = 10
    cloud_stamp_tolerance_s: float = 0.0015
    joint_state_buffer_s: float = 5.0
    reset_timeout_s: float = 30.0
    # Replayable snapshots: each /grasp_run/start writes snapshot_<stamp>.npz here ("" = off).
    snapshot_dir: str = ""

    def with_overrides(self, **kwargs: Any) -> "ExecutorParams":
        return replace(self, **kwargs)


def params_from_dict(values: dict[str, Any]) -> ExecutorParams:
    """Builds params from a flat dict, ignoring unknown keys but casting known ones."""
    defaults = ExecutorParams()
    kwargs = {}
    for f in fields(ExecutorParams):
        if f.name not in values:
            continue
        kind, value = type(getattr(defaults, f.name)), values[f.name]
        if kind is bool and isinstance(value, str):  # bool("false") would be True
            value = value.strip().lower() in ("1", "true", "yes", "on")
        kwargs[f.name] = kind(value)
    return ExecutorParams(**kwargs)


def load_params(path: str | Path | None = None) -> ExecutorParams:
    """Reads the `/**: ros__parameters` block of a ROS parameter file."""
    with open(path or DEFAULT_PARAMS_FILE) as f:
        raw = yaml.safe_load(f) or {}
    block = raw.get("/**", {}).get("ros__parameters", {})
    return params_from_dict(block)
