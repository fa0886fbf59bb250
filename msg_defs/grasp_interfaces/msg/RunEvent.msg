# What the executor is doing, as it happens, on grasp_run/events: each request it takes
# (REQUEST), each stage of a pick it enters (STAGE) and each answer it gives (ANSWER).
# For viewers and recordings; the Pick action and the Trigger services stay the interface.
uint8 REQUEST=0
uint8 STAGE=1
uint8 ANSWER=2

# stamp: node time of the event; frame_id: the frame of `grasp` (the world frame).
std_msgs/Header header
uint8 kind
# What runs: "pick" (a grasp_run/pick goal), "start", "reset" or "look".
string request
# REQUEST: the goal's fields; STAGE: the stage and, while screening, candidate i of n.
string detail
# STAGE: the stage entered; ANSWER: the stage that failed ("" on success).
string stage
# Once a pick has frozen its cloud: that cloud's header stamp (zero before).
builtin_interfaces/Time cloud_stamp
# ANSWER: success and the report the caller got.
bool success
string message
# Once a pick has chosen a candidate (its later stages and its answer): the candidate's
# grasp pose (contact point; rotation columns approach, closing, finger thickness) and the
# width measured from the cloud [m].
bool has_grasp
geometry_msgs/Pose grasp
float32 width
