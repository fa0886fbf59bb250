"""The open-Panda-hand collision filter: equal to a point-by-point reference, and it sees
what the baseline's thin-finger filter misses (a neighbour beside the open fingers)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.collision import ModelFreeCollisionDetector
from graspnet_ros.grasp_detector import DetectorConfig, GraspDetector
from graspnet_ros.grasps import GraspArray
from graspnet_ros.gripper import PANDA_GRIPPER
from graspnet_ros.hand_collision import HandCollisionFilter


def grasp_row(t, R, depth, width=0.04):
    row = np.zeros(17)
    row[0], row[1], row[2], row[3] = 1.0, width, 0.02, depth
    row[4:13] = np.asarray(R).reshape(9)
    row[13:16] = t
    row[16] = -1
    return row


FLOOR = np.array([0.0, 0.0, 1.0, 0.0])   # support plane z = 0: heights are z

# top-down: approach -z, closing +y, thickness +x (columns of R)
TOP_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def box_points(centre, size, step=0.004):
    """Points on the surface of an axis-aligned box [m]."""
    axes = [np.arange(-s / 2, s / 2 + 1e-9, step) for s in size]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on_face = np.any(np.isclose(np.abs(g), np.asarray(size) / 2, atol=step / 2), axis=1)
    return g[on_face] + centre


def table(z=0.0, half=0.15, step=0.004):
    xs = np.arange(-half, half, step)
    x, y = np.meshgrid(xs, xs)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], 1)


def reference_hits(rows, points, margin):
    out = []
    for r in rows:
        R, t, d = r[4:13].reshape(3, 3), r[13:16], r[3]
        local = (points - t) @ R
        inside = np.zeros(len(points), bool)
        for name, (lo, hi) in PANDA_GRIPPER.boxes(d).items():
            if name != "closing":
                inside |= np.all((local > lo - margin) & (local < hi + margin), axis=1)
        out.append(int(inside.sum()))
    return np.array(out)


@pytest.mark.parametrize("margin", [0.0, 0.003])
def test_hits_equal_a_point_by_point_reference(margin):
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.3, 0.3, (400, 3))
    rows = np.stack([grasp_row(rng.uniform(-0.05, 0.05, 3), R, rng.choice([0.01, 0.02, 0.03, 0.04]))
                     for R in Rotation.random(300, random_state=2).as_matrix()])
    hand = HandCollisionFilter(points, voxel_size=0.0, margin=margin)
    hits = hand.hits(rows)
    assert np.array_equal(hits, reference_hits(rows, points, margin))
    assert (hits > 0).any() and (hits == 0).any()   # both cases occur
    assert np.array_equal(hand.collides(rows, max_points=2), hits > 2)


def test_free_grasp_neighbour_beside_the_open_finger_and_too_deep():
    cube = box_points([0, 0, 0.02], [0.04, 0.04, 0.04])             # 40 mm cube on z = 0
    scene = np.concatenate([table(), cube])
    free = grasp_row([0, 0, 0.04], TOP_DOWN, depth=0.02)
    too_deep = grasp_row([0, 0, 0.01], TOP_DOWN, depth=0.04)        # fingertips 30 mm under the table
    hand = HandCollisionFilter(scene, voxel_size=0.0)
    assert hand.hits(free[None])[0] == 0
    assert hand.collides(too_deep[None])[0]
    # a neighbour 5 mm beyond the open finger's inner face (y = 0.04 + 0.005): inside the
    # 14 mm pad of the open hand, outside the baseline's fingers at the predicted 45 mm width
    neighbour = box_points([0, 0.045 + 0.02, 0.02], [0.04, 0.04, 0.04])
    crowded = np.concatenate([scene, neighbour])
    narrow = grasp_row([0, 0, 0.04], TOP_DOWN, depth=0.02, width=0.045)
    assert HandCollisionFilter(crowded, voxel_size=0.0).collides(narrow[None])[0]
    assert not ModelFreeCollisionDetector(crowded, voxel_size=0.005).detect(narrow[None])[0]


def test_detector_takes_either_filter_and_refuses_an_unknown_one():
    cloud = np.concatenate([table(0.0, 0.2), box_points([0, 0, 0.02], [0.04, 0.04, 0.04])]) + [0, 0, 0.5]
    for model in ("panda", "graspnet"):
        det = GraspDetector(DetectorConfig(allow_random_weights=True, num_point=4096, collision_model=model))
        res = det.detect(cloud)
        assert res.counts["collision_free"] <= res.counts["decoded"]
    with pytest.raises(ValueError, match="collision_model must be one of"):
        GraspDetector(DetectorConfig(allow_random_weights=True, collision_model="vgn"))


@pytest.mark.parametrize("model, min_depth", [("panda", 0.0), ("panda", 0.005), ("graspnet", 0.0)])
def test_checking_best_first_gives_the_top_k_of_checking_every_grasp(model, min_depth):
    # random weights decode hundreds of grasps; the detector stops checking once top_k
    # survive NMS, and must return what filtering all of them would (with the depth
    # ladder: what laddering all of them would)
    rng = np.random.default_rng(0)
    cloud = np.concatenate([table(0.0, 0.2)] + [box_points([*rng.uniform(-0.12, 0.12, 2), 0.02], [0.04] * 3)
                                                 for _ in range(5)]) + [0, 0, 0.5]
    cfg = dict(allow_random_weights=True, num_point=4096, collision_model=model, top_k=5,
               collision_min_depth=min_depth)
    plane = np.array([0.0, 0.0, 1.0, -0.5])       # the table z = 0.5, objects above it
    det = GraspDetector(DetectorConfig(**cfg))
    res = det.detect(cloud, support_plane=plane)
    decoded = GraspDetector(DetectorConfig(**{**cfg, "top_k": 4096}, run_collision=False,
                                           nms_translation_thresh=0.0)).detect(cloud, support_plane=plane).grasps
    assert len(decoded) == res.counts["decoded"] > res.counts["collision_checked"] > 0
    if model == "panda":
        rows, mask = det._shallower_if_colliding(decoded.sorted_by_score().to_array(),
                                                 HandCollisionFilter(cloud).collides,
                                                 det._table_only_test(cloud, plane))
        decoded = GraspArray(rows)
    else:
        mask = ModelFreeCollisionDetector(cloud, voxel_size=0.01).detect(decoded)
    expected = decoded[~mask].nms().top_k(5).to_array()
    assert len(expected) == 5
    np.testing.assert_array_equal(res.grasps.to_array(), expected)


def test_a_grasp_of_a_plate_colliding_with_the_table_is_kept_shallower_down_to_the_limit():
    """A 12 mm plate on the table: top-down at 20 mm the fingertips enter the table; 10 mm
    deep they stand 2 mm above it. With collision_min_depth the grasp comes back at the
    first free depth of the ladder (20 -> 15 -> 10 mm); a grasp of thin air colliding only
    through its housing stays refused, and without the option nothing changes."""
    plate = box_points([0.0, 0.0, 0.006], [0.05, 0.03, 0.012])
    cloud = np.concatenate([plate, table(z=0.0)])
    on_top = grasp_row([0.0, 0.0, 0.012], TOP_DOWN, depth=0.02)
    buried = grasp_row([0.0, 0.0, 0.012 - 0.05], TOP_DOWN, depth=0.02)  # hand inside the table
    rows = np.stack([on_top, buried])
    hand = HandCollisionFilter(cloud)
    assert hand.collides(rows).all()

    det = GraspDetector.__new__(GraspDetector)     # the filter step alone: no network needed
    det.config = DetectorConfig(collision_min_depth=0.005)
    out, hit = det._shallower_if_colliding(rows, hand.collides, det._table_only_test(cloud, FLOOR))
    assert list(hit) == [False, True]
    assert out[0, 3] == pytest.approx(0.010) and np.array_equal(out[0, 4:], on_top[4:])
    for off in (DetectorConfig(collision_min_depth=0.0), DetectorConfig(collision_min_depth=0.005)):
        det.config = off                        # the option off, or no support plane known
        table_only = det._table_only_test(cloud, FLOOR if off.collision_min_depth == 0 else None)
        out, hit = det._shallower_if_colliding(rows, hand.collides, table_only)
        assert table_only is None and hit.all() and np.array_equal(out, rows)


def test_a_grasp_whose_fingers_enter_an_object_is_not_made_shallower():
    """10 mm above a box 90 mm long across the closing axis, the open fingers (80 mm apart)
    reach 10 mm into it at 20 mm depth and clear it at 5 mm: the hand met the object, not
    the table, so the ladder leaves it refused (shallower, it would close on air)."""
    cloud = np.concatenate([box_points([0.0, 0.0, 0.02], [0.03, 0.09, 0.04]), table(z=0.0)])
    hover = grasp_row([0.0, 0.0, 0.05], TOP_DOWN, depth=0.02)[None]
    hand = HandCollisionFilter(cloud)
    shallow = hover.copy()
    shallow[0, 3] = 0.005
    assert hand.collides(hover)[0] and not hand.collides(shallow)[0]
    det = GraspDetector.__new__(GraspDetector)
    det.config = DetectorConfig(collision_min_depth=0.005)
    out, hit = det._shallower_if_colliding(hover, hand.collides, det._table_only_test(cloud, FLOOR))
    assert hit[0] and out[0, 3] == pytest.approx(0.02)
