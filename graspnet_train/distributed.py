"""torch.distributed plumbing for training under torchrun: process group, DDP, batch shards."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import torch
import torch.distributed as dist
import torch.nn as nn

T = TypeVar("T")

_ENV = ("RANK", "WORLD_SIZE", "LOCAL_RANK")


@dataclass(frozen=True)
class DistInfo:
    """This process's place in the job; a plain single-process run is rank 0 of 1, not enabled."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")
    enabled: bool = False


def launched_by_torchrun() -> bool:
    return all(k in os.environ for k in _ENV)


def init_from_env(device: torch.device) -> DistInfo:
    """Joins the torchrun job when its environment variables are set (nccl on CUDA, each rank
    on cuda:LOCAL_RANK; gloo on CPU); otherwise a single-process DistInfo on `device`."""
    if not launched_by_torchrun():
        return DistInfo(device=device)
    rank, world, local = (int(os.environ[k]) for k in _ENV)
    if device.type == "cuda":
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)
        dist.init_process_group("nccl", rank=rank, world_size=world, device_id=device)
    else:
        dist.init_process_group("gloo", rank=rank, world_size=world)
    return DistInfo(rank, world, local, device, True)


def is_main() -> bool:
    """Rank 0 (or no process group): the one process that writes files and evaluates."""
    return not dist.is_initialized() or dist.get_rank() == 0


def barrier(info: DistInfo) -> None:
    if info.enabled:
        # naming the device keeps nccl from guessing one GPU per rank
        dist.barrier(device_ids=[info.local_rank] if info.device.type == "cuda" else None)


def shutdown(info: DistInfo) -> None:
    if info.enabled and dist.is_initialized():
        dist.destroy_process_group()


def shard(items: list[T], info: DistInfo) -> list[T]:
    """Rank r's items r, r + W, r + 2W, ... of `items`, padded by wrapping round to a multiple
    of the world size W, so every rank takes the same number of steps (a missing one would
    hang the others' all-reduce) and step k of the job covers items kW .. kW + W - 1."""
    if info.world_size == 1 or not items:
        return list(items)
    pad = -len(items) % info.world_size
    padded = list(items) + [items[i % len(items)] for i in range(pad)]
    return padded[info.rank::info.world_size]


class TrainGraph(nn.Module):
    """`step(net, *args)` as a module's forward. The training graph calls the net's
    submodules directly (loss.train_forward), never net.forward, and DDP only all-reduces
    gradients of a backward that follows its own forward; so DDP wraps this."""

    def __init__(self, net: nn.Module, step: Callable[..., object]):
        super().__init__()
        self.net = net
        self._step = step

    def forward(self, *args, **kwargs):
        return self._step(self.net, *args, **kwargs)


def wrap(graph: TrainGraph, info: DistInfo) -> nn.Module:
    """DDP around the training graph in a distributed run (gradients averaged over the ranks
    in backward), the graph itself otherwise."""
    if not info.enabled:
        return graph
    # no device_ids: DDP would then copy every input tensor to the GPU, label tensors
    # included; train_forward moves what it needs, as in a single-process run
    return nn.parallel.DistributedDataParallel(graph)


def mean_over_ranks(values: dict[str, float], info: DistInfo) -> dict[str, float]:
    """Each value averaged over the ranks (every rank must pass the same keys)."""
    if not info.enabled or not values:
        return values
    keys = sorted(values)
    t = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=info.device)
    dist.all_reduce(t)
    return {k: float(v) / info.world_size for k, v in zip(keys, t.tolist())}
