# grasp_view recorder (grasp_view/recorder_node.py). Defaults, descriptions and ranges live in
# RecorderParams there; this file lists every one. All are read once at startup.
/**:
  ros__parameters:
    output: ""               # the bag directory to create (must not exist); "": recording_<UTC time>
    cloud_period_s: 10.0     # besides every cloud a pick froze, one cloud per this much log time
    delay_s: 15.0            # log time a message waits before it is written (the cloud rule needs it)
    compress: true           # zstd-compressed MCAP chunks
