# grasp_run executor (grasp_run/executor_node.py). Units are in the names: m, rad, s, N.
# Defaults, descriptions and ranges live in grasp_run/params.py (ExecutorParams); this file
# lists every one. Live (`ros2 param set` applies from the next /grasp_run/start, /reset or
# /look): the width scan, grasp geometry, gripper, screening, free-motion search (all but
# free_plan_verify_step_m), Cartesian lines, timing, execution tolerances and timeouts,
# cloud_stamp_tolerance_s and snapshot_dir. The rest (IK, collision world, buffers,
# free_plan_verify_step_m, frames, robot model) is read once at startup.
/**:
  ros__parameters:
    # use_sim_time is not set here: wall time by default, as on a real robot; the
    # simulator's launchers (demo, harness, tests) pass -p use_sim_time:=true.
    # Width scan: r from r_min to r_max in r_step; a plateau is two successive
    # steps growing <= width_plateau_tol (relative); its START is the width.
    width_scan_r_min: 0.015
    width_scan_r_max: 0.080
    width_scan_r_step: 0.005
    width_plateau_tol: 0.05
    width_min_points: 10          # fewer points in the ball: the row does not count
    # Refused when the finger pads' 20 mm band sees less than w - this: on a 60 mm cylinder
    # that is a grasp ~29 mm off its axis, met by the pads at ~37 deg. A box closed along its
    # diagonal and somewhat off-centre still passes: it turns flat between the pads.
    width_pads_tol_m: 0.012
    # Move each grasp along its closing axis to the middle of its measured width before
    # planning (the close command assumes both fingers meet the object at half the width).
    centre_on_width: true
    # Grasp geometry: fingertips at contact + approach * depth.
    default_depth_m: 0.02         # when a candidate carries no depth
    descend_gap_m: 0.0            # stop this much short of the nominal depth
    depth_backoff_step_m: 0.01    # approach blocked (palm vs a flat top): retry this much
    min_depth_m: 0.002            # shallower, ending at this depth (flat objects: fingertips vs table)
    tilt_step_deg: 15.0           # still blocked: approach turned this much towards vertical
                                  # about the closing axis at a time, up to vertical (0 = off)
    table_rise_max_m: 0.006       # fingers still at the table at min_depth_m: hand raised along
                                  # its approach until they clear it, by at most this (0 = off)
    table_rise_min_cover_m: 0.004 # kept only while the pads still reach this far below the
                                  # object's top seen between them
    approach_dist_m: 0.07         # hover = grasp pose backed off along the approach
    lift_height_m: 0.10           # lift = grasp pose + this along world +z
    # Gripper (grasp_run/grip.py), through control_msgs/action/GripperCommand: each finger is
    # commanded grip_squeeze past w/2 so they press at max_effort. When the hand's goal ends
    # (reached or stalled; and again after LIFT) the opening (sum of both fingers) must lie
    # above the command's (+ grip_reach_tolerance: else nothing stopped them) and at most
    # grip_tolerance_outer above the measured width w.
    grip_squeeze_m: 0.010
    grip_reach_tolerance_m: 0.002
    grip_tolerance_outer_m: 0.008
    # Stopped wider than that but both fingers travelled in from open (both press on it):
    # the scan under-read the object; lift it and judge the lift against that opening.
    # false = refuse such a close, as "blocked early".
    grip_accept_wider: true
    max_effort_n: 20.0            # grip force limit: the close goal's max_effort
    # Screening: candidates in score order, at most this many.
    max_candidates: 10
    # IK (damped least squares on the Pinocchio model, hand frame).
    ik_random_seeds: 6            # extra random restarts when the seeded branches fail
    ik_max_iter: 150
    ik_pos_tol_m: 0.0001
    ik_rot_tol_rad: 0.001
    ik_damping: 0.001
    joint_limit_margin_rad: 0.01  # stay this far inside the datasheet limits
    ik_rng_seed: 7
    # Collision world on the snapshot cloud.
    collision_voxel_m: 0.005      # octree resolution
    table_z_m: 0.20               # table top: a box below this plane
    table_clearance_m: 0.005      # cloud points this close above the table are the table
    hand_table_clearance_m: 0.001 # the hand and fingers stay this far above the table in every planned pose
    # Free motion (OMPL RRTConnect in joint space).
    free_plan_timeout_s: 1.0
    free_plan_check_step_rad: 0.05    # while exploring
    free_plan_retry_step_rad: 0.02    # a finer second try when no coarse segment verifies
    free_plan_verify_step_m: 0.02     # most robot motion between checks of the returned path;
                                      # the path keeps half of it clear of everything, but
                                      # where it leaves its start or reaches its goal
    free_plan_escape_m: 0.2           # robot motion from an end that is close to something
                                      # (fingers around an object) in which RRTConnect may
                                      # pass close to things too
    # Cartesian lines (APPROACH, LIFT).
    cartesian_step_m: 0.005
    max_joint_jump_rad: 0.1       # between successive 5 mm waypoints
    # Ruckig timing: fractions of the datasheet's velocity, acceleration and jerk limits.
    velocity_scale: 0.3
    acceleration_scale: 0.3
    jerk_scale: 0.3
    traj_dt_s: 0.02               # sample spacing of the sent trajectories
    # Execution.
    start_tolerance_rad: 0.03     # measured state vs a segment's first point before sending
    goal_tolerance_rad: 0.01      # measured state vs its last point to call it done
    segment_timeout_margin_s: 3.0 # beyond the trajectory's duration
    gripper_timeout_s: 3.0        # a gripper goal may take this much longer than its travel
    max_grasp_age_s: 5.0          # an older BestGrasp is refused (is the detector running?)
    allow_cloud_fallback: false   # true: a BestGrasp whose cloud is gone is screened on the latest
    joint_state_timeout_s: 1.0    # no joint state this long (wall time): the run is abandoned
    cloud_buffer_size: 10         # recent clouds kept to find the one a BestGrasp came from
    cloud_stamp_tolerance_s: 0.0015
    joint_state_buffer_s: 5.0     # joint-state history kept to look up the cloud's stamp
    # A look-around (/grasp_run/look) sets the detector's fuse_views to this from its first
    # look until a pick moves the arm or the arm resets (back to 1); 1 = never fuse.
    look_fuse_views: 3
    detector_node: graspnet_detector   # whose fuse_views (resolved in this namespace)
    # The pose of a cloud's frame (its header's frame_id) in world_frame at the cloud's stamp:
    # tf = from /tf and /tf_static; fk = forward kinematics of the joint state at that stamp
    # (base_frame taken at world_frame; a cross-check of TF). Planning takes base_frame, the
    # robot model's root, at world_frame.
    frame_source: tf
    world_frame: world
    base_frame: panda_link0
    # Robot model: a URDF file, or "" = the URDF text on robot_description (latched), waited
    # for robot_description_timeout_s at startup; if none arrives, the package's own URDF.
    urdf_path: ""
    robot_description_timeout_s: 10.0
    # Each /grasp_run/start saves what it snapshotted and decided to
    # <snapshot_dir>/snapshot_<stamp>.npz (replay: scripts/replay_snapshot.py); "" = off.
    snapshot_dir: ""
