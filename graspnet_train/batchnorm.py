"""BatchNorm statistics recomputed for the final weights ("precise BN") before a model is
evaluated or exported.

The running statistics that training leaves behind are a moving average over the last
iterations' weights. When the weights still move fast (a fresh Adam state on a trained
net, first epoch) they lag the weights: that eval-mode network decoded no grasp on any
held-out view. Statistics averaged over 20 training batches with the final weights gave
it back its grasps (detector precision@10 0.17 on 16 views, 0 before). So each exported
model gets statistics from its own weights: a plain average over `batches` training
batches, through the training graph, without gradients.
"""

from __future__ import annotations

import numpy as np
import torch

from graspnet_train.dataset import collate
from graspnet_train.loss import train_forward


def recalibrate_batchnorm(net: torch.nn.Module, dataset, batches: int = 20, batch_size: int = 2,
                          seed: int = 0, device=None, max_stage2_seeds: int | None = 256) -> None:
    """Replaces every BatchNorm's running mean and variance by their average over `batches`
    random training batches of `dataset` with the current weights. Leaves `net` in the
    mode it was in."""
    bns = [m for m in net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if batches <= 0 or not bns or len(dataset) == 0:
        return
    was_training = net.training
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    net.train()
    with torch.no_grad():
        for k in range(batches):
            # momentum 1/(k+1) makes the running value the plain average of the k+1 batches;
            # set explicitly because the backbone's fused rows path has no momentum=None mode
            for m in bns:
                m.momentum = 1.0 / (k + 1)
            idx = rng.integers(len(dataset), size=batch_size)
            train_forward(net, collate([dataset[int(i)] for i in idx]), device,
                          max_stage2_seeds=max_stage2_seeds, generator=gen)
    for m, mom in zip(bns, momenta):
        m.momentum = mom
    net.train(was_training)
