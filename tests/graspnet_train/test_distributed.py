"""Training under torchrun (graspnet_train.distributed): two CPU ranks on gloo take the
gradient a single process gets by averaging those of their two batches, and
scripts/train.py runs end to end with rank 0 alone writing.

The ranks run this file as a script (`worker`), launched by torchrun in a process group of
its own that is killed afterwards."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
NUM_POINT = 2000
STAGE2_SEEDS = 32
TOL = dict(rtol=1e-4, atol=1e-6)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _torchrun(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
           "--master_addr", "127.0.0.1", "--master_port", str(_free_port()), *args]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
               OMP_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    finally:
        # the ranks are torchrun's children: the whole group goes, whatever happened
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    return subprocess.CompletedProcess(cmd, proc.returncode, out, "")


def _net_and_items(root):
    from graspnet_ros.model.graspnet import GraspNet
    from graspnet_train.dataset import GraspViewDataset, scene_files

    torch.manual_seed(0)
    net = GraspNet()
    net.train()
    return net, GraspViewDataset(scene_files(root, "train"), num_point=NUM_POINT, seed=0)


def _step(module, batch, generator):
    from graspnet_train.loss import get_loss, train_forward

    return get_loss(train_forward(module, batch, max_stage2_seeds=STAGE2_SEEDS, generator=generator))


def _generator(i: int) -> torch.Generator:
    return torch.Generator().manual_seed(100 + i)


def _grads(net) -> dict[str, torch.Tensor]:
    return {n: p.grad.detach().clone() for n, p in net.named_parameters()}


def worker(root: str, out: str) -> None:
    """One rank: one DDP step on training item `rank` (rank 0 saves the resulting gradients)."""
    from graspnet_train import distributed as dist
    from graspnet_train.dataset import collate

    torch.set_num_threads(1)
    info = dist.init_from_env(torch.device("cpu"))
    assert info.enabled and info.world_size == 2
    net, ds = _net_and_items(root)
    (items,) = dist.shard([[0], [1]], info)
    model = dist.wrap(dist.TrainGraph(net, _step), info)
    loss, _ = model(collate([ds[i] for i in items]), _generator(items[0]))
    loss.backward()
    if dist.is_main():
        torch.save(_grads(net), out)
    dist.barrier(info)
    dist.shutdown(info)


def test_two_ranks_get_the_average_of_the_single_process_batch_gradients(small_scene_dir, tmp_path):
    """BatchNorm is per rank (no SyncBatchNorm, scripts/train.py), so the single-process
    equivalent is the mean of the per-batch gradients, not the gradient of the joined batch."""
    from graspnet_train.dataset import collate

    root, _ = small_scene_dir
    out = tmp_path / "grads.pt"
    run = _torchrun([__file__, "worker", str(root), str(out)], timeout=150)
    assert run.returncode == 0, run.stdout[-3000:]
    ddp = torch.load(out)

    threads = torch.get_num_threads()
    torch.set_num_threads(1)                 # the ranks' reductions, bit for bit
    try:
        net, ds = _net_and_items(root)
        per_batch = []
        for i in (0, 1):
            net.zero_grad()
            _step(net, collate([ds[i]]), _generator(i))[0].backward()
            per_batch.append(_grads(net))
    finally:
        torch.set_num_threads(threads)
    ref = {n: (per_batch[0][n] + per_batch[1][n]) / 2 for n in per_batch[0]}

    assert ddp.keys() == ref.keys()
    for n in ref:
        torch.testing.assert_close(ddp[n], ref[n], **TOL, msg=lambda m, n=n: f"{n}: {m}")
    # without the all-reduce rank 0 would keep its own batch's gradient: that must not pass
    assert not all(torch.allclose(per_batch[0][n], ref[n], **TOL) for n in ref)


@pytest.mark.slow
def test_torchrun_train_script_rank0_alone_writes_and_resumes(small_scene_dir, tmp_path):
    """Two launches of two ranks each (about 40 s apiece on 2 busy cores)."""
    root, _ = small_scene_dir
    run = tmp_path / "run"
    args = [str(REPO / "scripts/train.py"), "--data", str(root), "--out", str(run), "--device", "cpu",
            "--batch-size", "1", "--num-point", str(NUM_POINT), "--max-stage2-seeds", str(STAGE2_SEEDS),
            "--bn-batches", "1"]
    # evaluation on rank 0 while the other waits at the barrier
    first = _torchrun([*args, "--epochs", "1", "--val-views", "1"], timeout=240)
    assert first.returncode == 0, first.stdout[-3000:]
    # 2 training views, 2 ranks, 1 view each: one step per epoch
    ck = torch.load(run / "checkpoint.tar", weights_only=False)
    assert (ck["epoch"], ck["iter_in_epoch"], ck["global_iter"], ck["world_size"]) == (1, 0, 1, 2)
    assert len((run / "log.jsonl").read_text().splitlines()) == 1       # appended by one rank only
    assert first.stdout.count("weights: ") == 1
    assert (run / "graspnet_panda.tar").exists() and not list(run.glob("*.tmp"))

    again = _torchrun([*args, "--epochs", "2", "--resume", "--val-views", "0"], timeout=240)
    assert again.returncode == 0, again.stdout[-3000:]
    assert again.stdout.count("resumed ") == 1
    ck = torch.load(run / "checkpoint.tar", weights_only=False)
    assert (ck["epoch"], ck["global_iter"]) == (2, 2)
    assert [line.count('"epoch": ') for line in (run / "log.jsonl").read_text().splitlines()] == [1, 1]


if __name__ == "__main__" and sys.argv[1:2] == ["worker"]:
    worker(*sys.argv[2:4])
