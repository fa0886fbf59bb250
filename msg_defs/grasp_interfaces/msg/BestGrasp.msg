# The detector's result for one point cloud: the top-1 grasp and the whole top-K list.
#
# Pose and candidates travel in one message so a consumer can never pair a top-1 from one
# frame with candidates from another: a snapshot of this message is self-consistent.
#
# pose.header.frame_id is "world" (= panda_link0). pose.header.stamp is the stamp of the
# point cloud the grasps were computed from (not the time of publication), so the executor
# can take that very cloud and the joint state at that instant.
geometry_msgs/PoseStamped pose

# Top-1 fields, equal to candidates[0] (see GraspCandidate for units and meaning).
float32 width
float32 depth
float32 score

# The top-K grasps of this frame, score-descending; candidates[0] is the top-1 above.
# Scores are comparable within this list only.
GraspCandidate[] candidates
