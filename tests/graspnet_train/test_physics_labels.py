"""try_grasp on a 50 x 40 x 60 mm box: the outcomes a top-down grasp must give in physics."""

import numpy as np
import pytest

from graspnet_train.physics_labels import OUTCOMES, TrialConfig, hand_pose_from_grasp, settle_object, try_grasp
from panda_sim.world import ObjectSpec, TableSpec

TABLE_Z = TableSpec().top_z
SIZE = (0.05, 0.04, 0.06)   # closing across the 50 mm edge (world x)
CENTRE_XY = (0.45, 0.0)


@pytest.fixture(scope="module")
def box() -> ObjectSpec:
    spec = ObjectSpec("box", "box", SIZE, (*CENTRE_XY, TABLE_Z + SIZE[2] / 2 + 0.001), mass_kg=0.15)
    return settle_object(spec)


def top_down(x: float, y: float, z: float) -> np.ndarray:
    """Grasp frame approaching straight down, closing along world x."""
    T = np.eye(4)
    approach, closing = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
    T[:3, :3] = np.stack([approach, closing, np.cross(approach, closing)], axis=1)
    T[:3, 3] = (x, y, z)
    return T


def top_z(box: ObjectSpec) -> float:
    return box.position[2] + SIZE[2] / 2


def test_settled_box_rests_on_the_table(box):
    assert box.position[2] == pytest.approx(TABLE_Z + SIZE[2] / 2, abs=1e-3)


def test_hand_pose_puts_the_fingertips_at_the_depth():
    T = top_down(0.45, 0.0, 0.30)
    pos, quat = hand_pose_from_grasp(T, 0.03)
    # the hand sits 0.1122 m (joint 0.0584 + finger 0.0538) behind the fingertips at z = 0.27
    assert pos == pytest.approx([0.45, 0.0, 0.27 + 0.1122], abs=1e-9)
    assert len(quat) == 4


def test_centred_top_down_grasp_succeeds(box):
    trial = try_grasp(box, top_down(*CENTRE_XY, top_z(box)), depth_m=0.03)
    assert trial.outcome == "success", trial
    assert trial.success
    assert trial.gap_m == pytest.approx(SIZE[0], abs=0.006)      # pads a few mm into the soft contact
    assert trial.object_lift_m == pytest.approx(TrialConfig().lift_m, abs=0.01)


def test_finger_landing_on_the_box_top_is_contact_on_approach(box):
    # shifted 35 mm along the closing axis: one pad (inner face 40 mm from the centre) is over the top
    trial = try_grasp(box, top_down(CENTRE_XY[0] + 0.035, CENTRE_XY[1], top_z(box)), depth_m=0.03)
    assert trial.outcome == "contact on approach", trial
    assert "object" in trial.contact_with
    assert abs(trial.object_lift_m) < 0.002


def test_grasp_beside_the_box_closes_on_nothing(box):
    trial = try_grasp(box, top_down(CENTRE_XY[0], CENTRE_XY[1] + 0.10, top_z(box)), depth_m=0.03)
    assert trial.outcome == "closed on nothing", trial
    assert trial.gap_m < 0.002


def test_fingertips_below_the_table_top_hit_the_table(box):
    # beside the box, grasp point 5 mm above the table, tips 20 mm beyond it
    trial = try_grasp(box, top_down(CENTRE_XY[0], CENTRE_XY[1] + 0.10, TABLE_Z + 0.005), depth_m=0.02)
    assert trial.outcome == "contact on approach", trial
    assert "table" in trial.contact_with


def test_weak_squeeze_slips_on_lift(box):
    # 0.15 kg needs >= 0.74 N per pad at friction 1.0: 0.3 N cannot hold it
    trial = try_grasp(box, top_down(*CENTRE_XY, top_z(box)), depth_m=0.03, cfg=TrialConfig(close_force_n=0.3))
    assert trial.outcome == "slipped on lift", trial


def test_trials_are_deterministic(box):
    T = top_down(CENTRE_XY[0] + 0.01, CENTRE_XY[1], top_z(box))
    a, b = try_grasp(box, T, depth_m=0.02), try_grasp(box, T, depth_m=0.02)
    assert a == b
    assert a.outcome in OUTCOMES


def test_narrow_opening_hits_the_box(box):
    # approaching with 40 mm open across a 50 mm edge: the pads land on the top face
    trial = try_grasp(box, top_down(*CENTRE_XY, top_z(box)), depth_m=0.03, width_m=0.04)
    assert trial.outcome == "contact on approach", trial
