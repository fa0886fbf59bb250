# All objects currently in the simulated scene, ground truth (see SimObject).
std_msgs/Header header
SimObject[] objects
