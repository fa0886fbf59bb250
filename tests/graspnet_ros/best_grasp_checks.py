"""What every published BestGrasp must satisfy, shared by the detector's node tests."""

import numpy as np

# The crop box of config/graspnet_params.yaml (world frame, m).
CROP_LO = np.array([-0.10, -0.35, 0.19])
CROP_HI = np.array([0.80, 0.35, 0.60])


def assert_well_formed(msg) -> None:
    """Frame world, 1..10 candidates in the crop box, score-descending, top-1 = candidates[0]."""
    assert msg.pose.header.frame_id == "world"
    assert 1 <= len(msg.candidates) <= 10
    pos = np.array([[c.pose.position.x, c.pose.position.y, c.pose.position.z]
                    for c in msg.candidates])
    assert np.all(pos >= CROP_LO - 1e-6) and np.all(pos <= CROP_HI + 1e-6), pos
    scores = [c.score for c in msg.candidates]
    assert scores == sorted(scores, reverse=True)
    top = msg.candidates[0]
    assert top.pose == msg.pose.pose
    assert (top.width, top.depth, top.score) == (msg.width, msg.depth, msg.score)
