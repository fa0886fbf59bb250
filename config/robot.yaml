# The Panda as every node sees it (plain YAML read by panda_description, not ROS params).

# Eye-in-hand depth camera: pose of camera_optical_frame in panda_hand.
# REP 103 optical axes: z forward (= the hand's approach axis), x right, y down.
# 78 mm beside the flange and 40 mm below it: at the observation pose the camera sits at
# world x = 0.385 m, about 0.35 m above the table, looking almost straight down.
camera_mount:
  xyz: [0.078, 0.0, 0.04]      # m, in panda_hand
  rpy: [0.0, 0.0, 0.0]         # rad, fixed-axis roll-pitch-yaw

# Observation pose (7 arm joints, rad): Franka's "ready" pose; link8 at x = 0.307 m,
# z = 0.59 m, hand pointing down. The sim starts here and /grasp_run/reset returns here.
observation_q: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

# Look-around poses (7 arm joints, rad each), tried in order by /grasp_run/look when the
# detector finds nothing from the observation pose: 10 cm closer (camera 0.25 m above the
# table, x = 0.42 m), then turned 0.3 rad about the base either way (camera 13 cm to the
# side). All inside the joint spread the training views were drawn from.
look_around_q:
  - [0.0, -0.685, 0.0, -2.556, 0.0, 1.871, 0.785]
  - [-0.3, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
  - [0.3, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
