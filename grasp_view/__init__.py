"""Seeing the running stack: a browser 3D view (viewer_node) and MCAP recordings (recorder_node)."""
