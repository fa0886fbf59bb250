"""BatchNorm statistics recomputed for the final weights (training/batchnorm.py)."""

import torch

from graspnet_ros.model.graspnet import GraspNet
from graspnet_ros.training.batchnorm import recalibrate_batchnorm
from graspnet_ros.training.dataset import GraspViewDataset, scene_files


def bn_stats(net):
    return {k: v.clone() for k, v in net.state_dict().items() if k.endswith(("running_mean", "running_var"))}


def test_stale_statistics_are_replaced_by_those_of_the_current_weights(small_scene_dir):
    root, _ = small_scene_dir
    ds = GraspViewDataset(scene_files(root, "train"), num_point=4000, seed=0)
    torch.manual_seed(0)
    net = GraspNet().eval()
    recalibrate_batchnorm(net, ds, batches=2, seed=1)
    fresh = bn_stats(net)
    # stale statistics (as after weights moved fast): recalibration must not depend on them
    for m in net.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            m.running_mean += 5.0
            m.running_var *= 100.0
            m.momentum = 0.05
    recalibrate_batchnorm(net, ds, batches=2, seed=1)
    again = bn_stats(net)
    assert not net.training                                  # the mode it was in
    assert all(m.momentum == 0.05 for m in net.modules()
               if isinstance(m, torch.nn.modules.batchnorm._BatchNorm))
    for k in fresh:
        torch.testing.assert_close(again[k], fresh[k])
    assert any((v != 0).any() for k, v in fresh.items() if k.endswith("running_mean"))
