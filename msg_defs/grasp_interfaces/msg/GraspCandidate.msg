# One 6-DoF grasp proposed by the detector, in the frame of the BestGrasp that carries it.
#
# pose.position    : the grasp (contact) point, not the flange.
# pose.orientation : rotation R of the grasp frame. Column 0 = approach axis (points into
#                    the object), column 1 = closing axis (the fingers close along it; the
#                    width is measured along it), column 2 = finger-thickness axis.
geometry_msgs/Pose pose

# Opening predicted by the network [m] (dataset habit x1.2, clamped to 0.1). Logged for
# comparison only; the executor measures the width it executes from the point cloud.
float32 width

# How far past the contact point the fingertips reach along the approach axis [m]
# (one of 0.01, 0.02, 0.03, 0.04).
float32 depth

# Per-frame regression score (may exceed 1). Only comparable with the other candidates
# of the same BestGrasp: never threshold it absolutely, never compare across messages.
float32 score
