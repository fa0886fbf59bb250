"""panda_sim: the pybullet scene (Panda, table, objects, eye-in-hand depth camera) and its ROS 2 node."""
