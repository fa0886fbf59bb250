# panda_sim (panda_sim/sim_node.py; each parameter is described in panda_sim/params.py).
# Sim time is this node's own step count: it publishes /clock and does not itself use sim
# time. Live (`ros2 param set` applies from the next physics step): the four output rates
# clock_rate_hz, joint_state_rate_hz, camera_rate_hz, objects_rate_hz; the rest is read at
# startup. An unknown world stops the node with the list of known ones.
/**:
  ros__parameters:
    gui: false                    # pybullet GUI instead of headless DIRECT
    real_time_factor: 1.0         # sim s per wall s; 0 = as fast as possible (tests)
    physics_hz: 240.0
    world: pick_place             # worlds/<name>.yaml, a path to a world file, or "clutter"
    clutter_arrangement: packed   # packed | pile (world: clutter)
    clutter_num_objects: 5
    clutter_families: families    # worlds/<name>.yaml object families: families, eval_families, flat_families
    seed: 0                       # clutter layout and depth noise
    clock_rate_hz: 60.0           # sim-time rates of the outputs (/clock with each joint state)
    joint_state_rate_hz: 60.0
    camera_rate_hz: 2.0
    objects_rate_hz: 10.0
    publish_tf: true              # /tf with every joint state, /tf_static once (robot_description always)
    spin_rate_hz: 60.0            # callbacks (trajectories, gripper goals, services) served at this rate
    # RealSense-like depth camera: 640x480, vertical FOV 58 deg -> fx = fy = 433.0 px,
    # cx = 319.5, cy = 239.5 (pixel centres at integer coordinates), no distortion.
    camera_width: 640
    camera_height: 480
    camera_vfov_deg: 58.0
    camera_near_m: 0.05
    camera_far_m: 3.0
    camera_min_range_m: 0.10
    camera_max_range_m: 2.0
    # Stereo noise: disparity + N(0, sigma_px) with baseline 50 mm -> sigma_z = z^2 * sigma /
    # (fx * b) = 0.45 mm at the table (0.35 m).
    depth_noise: true
    depth_noise_baseline_m: 0.05
    depth_noise_sigma_px: 0.08
    depth_noise_dropout: 0.0
    # Contact and control (see panda_sim/scene.py ContactParams)
    solver_iterations: 100
    finger_friction: 1.5
    arm_position_gain: 0.2
    arm_velocity_gain: 1.0
    # Hand: control_msgs/action/GripperCommand on panda_hand_controller/gripper_cmd
    default_grip_force_n: 20.0    # N per finger when a goal's max_effort is <= 0
    hand_speed_mps: 0.05          # finger target speed: the 40 mm stroke in 0.8 s
    hand_goal_tolerance_m: 0.001  # reached: gap within 1 mm of the goal
    hand_stall_timeout_s: 0.4     # stalled: gap moved < 0.5 mm over 0.4 s (sim time)
