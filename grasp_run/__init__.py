"""The grasp executor: snapshot, width scan, candidate screening, planning, replay."""
