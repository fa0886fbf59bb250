"""The ROS edge every node shares: clouds, stamps, QoS, names, joint states, parameters."""
