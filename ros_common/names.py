"""Topic and service names of the stack, in one place so publishers and subscribers agree.

Relative, so `--ros-args -r __ns:=/robot1` moves a node into a namespace and `-r old:=new`
remaps one name; in the root namespace they resolve to the absolute names of the README's
interface table. /clock and TF stay absolute, as rclpy's time source, tf2 and RViz expect.
"""

CLOCK = "/clock"
TF = "/tf"
TF_STATIC = "/tf_static"
ROBOT_DESCRIPTION = "robot_description"
JOINT_STATES = "joint_states"
CLOUD = "camera/depth/points"
CAMERA_INFO = "camera/camera_info"
BEST_GRASP = "best_grasp"
GRASP_MARKERS = "grasp_poses"
ARM_TRAJECTORY = "panda_arm_controller/joint_trajectory"
GRIPPER_COMMAND = "panda_hand_controller/gripper_cmd"   # control_msgs/action/GripperCommand
PICK = "grasp_run/pick"                   # grasp_interfaces/action/Pick
START = "grasp_run/start"
RESET = "grasp_run/reset"
LOOK = "grasp_run/look"
STOP = "grasp_run/stop"
PLANNED_PATH = "grasp_run/planned_path"   # the selected candidate's hand path (markers)
EVENTS = "grasp_run/events"               # grasp_interfaces/RunEvent: requests, stages, answers
# Simulation-only: ground truth and scene control for tests and benchmarks.
SIM_OBJECTS = "sim/objects"
SIM_RESET = "sim/reset"
SIM_REMOVE_OBJECT = "sim/remove_object"
