# A gripper goal: the gap to move to and the most force to use getting there.
float64 position    # gap between the fingers [m]
float64 max_effort  # force limit [N]; 0 or less: the controller's default
