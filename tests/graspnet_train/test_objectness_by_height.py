"""Objectness recall split by object height: the seed counts eval_model sums over views."""

import numpy as np

from graspnet_train.metrics import objectness_by_height


def test_seeds_are_counted_by_the_height_of_the_object_under_them():
    heights = np.array([0.013, 0.05, 0.019])          # objects 0 and 2 are flat
    seed_obj = np.array([-1, 0, 0, 1, 1, 1, 2, -1])
    called = np.array([True, False, True, True, True, False, False, False])
    c = objectness_by_height(seed_obj, called, heights)
    # the table seed called an object counts nowhere; flat: 3 seeds, 1 hit; other: 3, 2
    assert c == {"seeds_flat": 3, "hits_flat": 1, "seeds_other": 3, "hits_other": 2}
    assert objectness_by_height(seed_obj, called, heights, flat_m=0.01)["seeds_flat"] == 0
