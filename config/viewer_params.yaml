# grasp_view browser view (grasp_view/viewer_node.py). Defaults, descriptions and ranges live
# in ViewerParams there; this file lists every one. All are read once at startup.
/**:
  ros__parameters:
    host: 127.0.0.1          # 0.0.0.0 serves the page to other machines too
    port: 8080               # a busy port is replaced by the next free one (logged); 0: any free one
    max_cloud_points: 30000  # drawn at most: every k-th row and column of the cloud
    cloud_rate_hz: 5.0       # most cloud updates per second sent to the page
    joint_rate_hz: 10.0      # most robot pose updates per second (none while no joint moves)
    world_frame: world       # the frame the scene is drawn in
    tf_tolerance_s: 0.05     # how far TF may be from a cloud's stamp
    niceness: 10             # the view yields the CPU to the pipeline on shared cores
