"""GraspNet-baseline network, its point operators, decode and checkpoint I/O in pure PyTorch."""
