# Detector node parameters (graspnet_ros/detector_params.py documents each one).
# "/**" so any node name reads them: `graspnet-detector --ros-args --params-file <this>`.
# Live (`ros2 param set` applies from the next cycle): top_k, rate_hz, the crop box,
# support_z, min_object_height, joint_state_tolerance_s, tf_tolerance_s and the cloud checks
# (min_range_m, max_range_m, max_out_of_range_share, support_plane_tolerance_m), fuse_views;
# the rest is read at startup.
/**:
  ros__parameters:
    # GraspNet weights: a .tar holding model_state_dict (the official graspnet-baseline
    # checkpoint-rs.tar layout). Relative paths are tried from the working directory, then
    # from the repository root. A missing or incompatible file stops the node with the load
    # report; it never runs on random weights unless allow_random_weights is true (tests).
    checkpoint_path: models/graspnet_panda.tar
    allow_random_weights: false
    device: auto            # auto (CUDA when present), cpu, cuda, cuda:N
    seed: 0
    # CPU threads for torch (0 = one per core). Measured on 2 cores (shipped weights,
    # 20k points): alone, 1.02 s per inference with 1 thread, 0.80 s with 2; beside a
    # real-time panda_sim, 1.11 s either way (sim real-time factor 1.0 either way); with a
    # busy-loop process added, 1.75 s with 1, 1.63 s with 2.
    torch_threads: 0

    # Network input: exactly num_point camera-frame points after voxel downsampling.
    num_point: 20000
    voxel_size: 0.005       # m; 0 = no downsampling

    # Published grasps per frame / inference rate on the newest cloud (wall clock).
    top_k: 10
    rate_hz: 1.0

    # Collision filter of the decoded grasps on the cropped (not the sampled) cloud.
    # panda: the Panda hand fully open (fingers, housing and approach corridor), as the
    # executor approaches; a grasp collides with more than hand_max_points cloud points
    # (voxel hand_voxel_size) inside it. On the 48 validation views it raised precision@10
    # from 0.35 to 0.62 over graspnet, the baseline's model-free filter at the predicted
    # width (the next three parameters; its demo's values).
    run_collision: true
    collision_model: panda
    hand_voxel_size: 0.005
    hand_max_points: 0
    # panda: a grasp colliding at its predicted depth is tried 5 mm shallower at a time down
    # to this depth [m] (the executor's min_depth_m) and kept at the first free one; 0 = the
    # predicted depth only. On 30 single flat objects it raised first-attempt picks from 14
    # to 22 (docs/results.md).
    collision_min_depth: 0.005
    collision_voxel_size: 0.01
    collision_thresh: 0.01
    approach_dist: 0.05

    # Table workspace in world (= panda_link0). z_min sits 1 cm below the table top
    # (z = 0.20) so the network sees the support surface; x/y a little wider than the table.
    crop_x_min: -0.10
    crop_x_max: 0.80
    crop_y_min: -0.35
    crop_y_max: 0.35
    crop_z_min: 0.19
    crop_z_max: 0.60

    # Objectness prior: seeds more than min_object_height above the support plane (world
    # z = support_z, the table top) are decoded even where the network's objectness head
    # misses them; our weights miss most thin, flat objects. Shipped weights, 184 held-out
    # sparse views (1-2 objects): pose precision@1 0.55 -> 0.56, @10 0.48 -> 0.47.
    # On by default since the executor's depth ladder ends at 5 mm (grasp_run_params.yaml:
    # min_depth_m), so grasps on the 11-18 mm objects it finds are no longer refused.
    # Shipped weights with both: single objects 49/50 at the first attempt; pile, 20 rounds:
    # GSR 88.5 %, DR 85 % (README, Status). 0 = the network's objectness alone.
    support_z: 0.20
    min_object_height: 0.01

    # fk: a cloud whose stamp has no joint state within this many seconds is skipped.
    joint_state_tolerance_s: 0.05

    # The pose of a cloud's frame (its header's frame_id, the camera) in world_frame at the
    # cloud's stamp: tf = from /tf and /tf_static (what the robot publishes); fk = forward
    # kinematics of the joint state at that stamp, with base_frame taken at world_frame
    # (a cross-check of TF). Read at startup.
    frame_source: tf
    world_frame: world
    base_frame: panda_link0
    # Plausibility before detection (graspnet_ros/cloud_checks.py). The camera's working
    # range, measured from its optical centre: points outside it are dropped, and a cloud
    # with more than max_out_of_range_share of its finite points outside is refused (not run,
    # nothing published: the latched /best_grasp keeps the last good grasp), e.g. depth in
    # mm read as m. The sim's sensor gives 0.10 .. 2.0 m of depth (sim_params.yaml).
    min_range_m: 0.05
    max_range_m: 3.0
    max_out_of_range_share: 0.1
    # Warn (do not refuse) when under 1 % of the cropped points lie within this of the table
    # plane z = support_z: a wrong world_frame or support_z? 0 = no check.
    support_plane_tolerance_m: 0.01
    # tf: a cloud stamped this close past the newest (or oldest) TF sample takes that sample.
    tf_tolerance_s: 0.05
    # Detect on the voxel-merged clouds of the last N still camera poses (1 = each cloud
    # alone). The executor's look-around sets it (its look_fuse_views) and resets it to 1.
    fuse_views: 1
