"""BatchNorm statistics recomputed for the final weights (training/batchnorm.py)."""

import torch

from graspnet_ros.model.graspnet import GraspNet
from graspnet_train.batchnorm import recalibrate_batchnorm
from graspnet_train.dataset import GraspViewDataset, scene_files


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


def test_one_batch_gives_that_batch_statistics(small_scene_dir):
    """With one batch the statistics are that batch's own (momentum 1/(k+1) = 1), so the
    eval-mode network reproduces the train-mode one on it, backbone included."""
    root, _ = small_scene_dir
    ds = GraspViewDataset(scene_files(root, "train"), num_point=4000, seed=0)
    one = torch.utils.data.Subset(ds, [0])
    torch.manual_seed(0)
    net = GraspNet()
    recalibrate_batchnorm(net, one, batches=1, batch_size=1)
    pc = ds[0]["point_clouds"][None]
    with torch.no_grad():
        net.train()
        for m in net.modules():
            if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                m.momentum = 0.0                     # keep the statistics while comparing
        train_mode = net.view_estimator({"point_clouds": pc})["objectness_score"]
        net.eval()
        eval_mode = net.view_estimator({"point_clouds": pc})["objectness_score"]
    # (the stored variance is the unbiased one: a small difference remains in deep layers)
    torch.testing.assert_close(eval_mode, train_mode, rtol=0.05, atol=0.05)
