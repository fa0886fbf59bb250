"""graspnet_ros: learned 6-DoF grasp detection for a simulated Franka Panda (ROS 2 Jazzy)."""
