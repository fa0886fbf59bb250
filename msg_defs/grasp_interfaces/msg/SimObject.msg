# Simulator ground truth for one object (published under /sim/*, for tests and benchmarks
# only: the detector and the executor never read it).
string name
# "box", "cylinder" or "mesh"
string shape
# Pose of the object's base frame in world (= panda_link0). For primitives the frame sits
# at the geometric centre; for meshes at the mesh origin as loaded.
geometry_msgs/Pose pose
# Size [m]: box = edge lengths along its own x, y, z; cylinder = (diameter, diameter,
# height); mesh = extents of its world-axis bounding box.
geometry_msgs/Vector3 dimensions
# Highest point of the object in world z [m] (top face for standing primitives).
float64 top_z
