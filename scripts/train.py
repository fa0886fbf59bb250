#!/usr/bin/env python3
"""Train GraspNet (graspnet_ros.model) on scenes from scripts/make_dataset.py.

  python scripts/train.py --data data/grasp_v1 --out data/runs/v1 --epochs 4
  python scripts/train.py --data data/grasp_v1 --out data/runs/v1 --resume     # continue
  torchrun --nproc_per_node=4 scripts/train.py --data data/grasp_v1 --out data/runs/v1  # 4 GPUs

CPU by default (CUDA when present, or --device). Fixed seed: same data + arguments give the
same run. Checkpoints (model + optimiser state, epoch, iteration, RNG states) go to
OUT/checkpoint.tar every --save-every iterations and at each epoch end; --resume picks the
latest up exactly where it stopped. Per epoch: mean training losses, then losses and top-K
precision (labels as judge, metrics.py) on the held-out 'val' scenes; one JSON line per
epoch in OUT/log.jsonl. The result OUT/graspnet_panda.tar holds {'model_state_dict': ...},
loadable by graspnet_ros.grasp_detector (config/graspnet_params.yaml checkpoint_path).

Under torchrun (graspnet_train.distributed) every rank trains a DistributedDataParallel copy
on its share of each step's batches (--batch-size per rank: one step covers world size x
--batch-size views); rank 0 alone writes checkpoints, log and weights and evaluates.

Before each epoch's evaluation and export, BatchNorm statistics are recomputed for the final
weights over --bn-batches training batches (graspnet_train.batchnorm).

Schedule (graspnet-baseline): Adam, lr decayed x0.1 at --lr-decay-epochs, BatchNorm momentum
0.1 x 0.5^(epoch // 2) (floor 0.001).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from graspnet_train import distributed as dist  # noqa: E402
from graspnet_train.loss import ANGLE_TARGETS  # noqa: E402


def pick_device(spec: str) -> torch.device:
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(spec)


def set_bn_momentum(net: torch.nn.Module, momentum: float) -> None:
    for m in net.modules():
        if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
            m.momentum = momentum


def lr_at(epoch: int, base: float, decay_epochs: list[int], rate: float = 0.1) -> float:
    return base * rate ** sum(epoch >= e for e in decay_epochs)


def evaluate(net, dataset, device, max_views: int | None, ks=(1, 10), nms: bool = True,
             loss_options: dict | None = None) -> dict:
    """Validation losses (training graph, eval-mode BN; get_loss keyword options) and top-K
    precision (inference)."""
    from graspnet_ros.model.decode import pred_decode
    from graspnet_train.dataset import collate
    from graspnet_train.loss import get_loss, train_forward
    from graspnet_train.metrics import evaluate_predictions

    net.eval()
    n = len(dataset) if max_views is None else min(max_views, len(dataset))
    sums: dict[str, float] = {}
    precs: dict[str, list[float]] = {}
    with torch.no_grad():
        for i in range(n):
            item = dataset[i]
            batch = collate([item])
            ep = train_forward(net, batch, device, max_stage2_seeds=None)
            loss, ep = get_loss(ep, **(loss_options or {}))
            for k, v in ep.items():
                if k.startswith("loss/"):
                    sums[k] = sums.get(k, 0.0) + float(v.detach() if torch.is_tensor(v) else v)
            out = net({"point_clouds": batch["point_clouds"].to(device)})
            rows = pred_decode(out)[0].cpu().numpy()
            res = evaluate_predictions(rows, item["grasp_points"].numpy(), item["grasp_level"].numpy(), ks, nms)
            for k, v in res.items():
                precs.setdefault(k, []).append(float(v))
    net.train()
    out = {f"val_{k[5:]}": v / max(n, 1) for k, v in sums.items()}
    out.update({f"val_{k}": float(np.mean(v)) for k, v in precs.items()})
    out["val_views"] = n
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="dataset directory from make_dataset.py")
    ap.add_argument("--out", required=True, help="run directory (checkpoints, log)")
    ap.add_argument("--epochs", type=int, default=4, help="4 x 800 views fits ~90 min on 2 CPU cores")
    ap.add_argument("--batch-size", type=int, default=2)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--lr-decay-epochs", default="3", help="comma list: lr x0.1 from these epochs")
    ap.add_argument("--bn-decay-step", type=int, default=2)
    ap.add_argument("--num-point", type=int, default=20000)
    ap.add_argument("--max-stage2-seeds", type=int, default=256,
                    help="object seeds per cloud through Stage 2 in training (0 = all)")
    ap.add_argument("--angle-target", choices=ANGLE_TARGETS, default="hard",
                    help="angle CE target: hard (baseline, best angle) or soft (all good angles, by score)")
    ap.add_argument("--score-every-angle", action="store_true",
                    help="teach the score head at every angle and depth (bad ones towards 0), not only the best")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="auto", help="auto (CUDA when present), cpu, cuda, cuda:N")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    ap.add_argument("--save-every", type=int, default=50, help="checkpoint every N iterations")
    ap.add_argument("--bn-batches", type=int, default=20,
                    help="training batches that recompute BatchNorm statistics for each epoch's "
                         "final weights before evaluation and export (0 = keep the running ones)")
    ap.add_argument("--val-views", type=int, default=24, help="held-out views scored per epoch (0 = none)")
    ap.add_argument("--max-iters", type=int, default=None, help="stop after this many iterations (smoke runs)")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.tar")
    ap.add_argument("--init", help="start from these weights (model_state_dict), e.g. a previous run")
    args = ap.parse_args(argv)

    from torch.utils.data import DataLoader

    from graspnet_ros.model.checkpoint import load_checkpoint
    from graspnet_ros.model.graspnet import GraspNet
    from graspnet_train.batchnorm import recalibrate_batchnorm
    from graspnet_train.dataset import GraspViewDataset, collate, scene_files
    from graspnet_train.loss import get_loss, train_forward

    if args.threads:
        torch.set_num_threads(args.threads)
    info = dist.init_from_env(pick_device(args.device))
    device = info.device
    say = print if dist.is_main() else (lambda *a, **k: None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.tar"
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    train_files = scene_files(args.data, "train")           # refuses held-out objects
    val_files = scene_files(args.data, "val")
    if not train_files:
        print(f"no training scenes in {args.data}", file=sys.stderr)
        return 2
    train_set = GraspViewDataset(train_files, args.num_point, seed=args.seed)
    val_set = GraspViewDataset(val_files, args.num_point, seed=args.seed + 1) if val_files else None
    ranks = f" x {info.world_size} ranks" if info.enabled else ""
    say(f"device {device}{ranks}; train {len(train_files)} scenes / {len(train_set)} views; "
        f"val {len(val_files)} scenes / {len(val_set) if val_set else 0} views")

    net = GraspNet().to(device)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    decay = [int(e) for e in args.lr_decay_epochs.split(",") if e.strip()]
    start_epoch, start_iter, global_iter = 0, 0, 0
    if args.resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location=device, weights_only=False)
        net.load_state_dict(ck["model_state_dict"])
        opt.load_state_dict(ck["optimizer_state_dict"])
        start_epoch, start_iter, global_iter = ck["epoch"], ck["iter_in_epoch"], ck["global_iter"]
        torch.set_rng_state(ck["torch_rng"])
        if start_iter and ck.get("world_size", 1) != info.world_size:
            # a step covers world-size batches, so a mid-epoch position means another place
            sys.exit(f"{ckpt_path} stopped mid-epoch with {ck.get('world_size', 1)} ranks; "
                     f"resume it with that many")
        say(f"resumed {ckpt_path}: epoch {start_epoch}, iteration {start_iter} of it ({global_iter} total)")
    elif args.init:
        say(load_checkpoint(net, args.init))
    net.train()

    def save(epoch, it_in_epoch, loss, path=ckpt_path):
        if not dist.is_main():
            return
        ranks = {"world_size": info.world_size} if info.enabled else {}
        tmp = path.with_name(path.name + ".tmp")
        torch.save(dict(model_state_dict=net.state_dict(), optimizer_state_dict=opt.state_dict(),
                        epoch=epoch, iter_in_epoch=it_in_epoch, global_iter=global_iter, loss=loss,
                        torch_rng=torch.get_rng_state(), args=vars(args), **ranks), tmp)
        os.replace(tmp, path)

    loss_options = dict(angle_target=args.angle_target, score_every_angle=args.score_every_angle)

    def step(module, batch, generator):
        ep = train_forward(module, batch, device, max_stage2_seeds=args.max_stage2_seeds or None,
                           generator=generator)
        return get_loss(ep, **loss_options)

    # BatchNorm stays per rank, no SyncBatchNorm: the layers call F.batch_norm on the module's
    # tensors (backbone rows path, heads' _bn_rows), so a converted SyncBatchNorm would never
    # run its forward and would sync nothing. Per-rank statistics over --batch-size clouds are
    # what a single-process step uses (thousands of rows per channel), and the running ones
    # are recomputed before evaluation and export anyway (recalibrate_batchnorm).
    model = dist.wrap(dist.TrainGraph(net, step), info)
    gen = torch.Generator().manual_seed(args.seed)
    log = open(out / "log.jsonl", "a") if dist.is_main() else None
    stop = False
    for epoch in range(start_epoch, args.epochs):
        lr = lr_at(epoch, args.lr, decay)
        for g in opt.param_groups:
            g["lr"] = lr
        set_bn_momentum(net, max(0.1 * 0.5 ** (epoch // args.bn_decay_step), 0.001))
        train_set.set_epoch(epoch)
        order = torch.Generator().manual_seed(args.seed * 1000 + epoch)
        perm = torch.randperm(len(train_set), generator=order).tolist()
        n_batches = math.ceil(len(perm) / args.batch_size)
        skip = start_iter if epoch == start_epoch else 0
        batches = [perm[b * args.batch_size:(b + 1) * args.batch_size] for b in range(n_batches)]
        batches = dist.shard(batches, info)
        n_batches = len(batches)
        batches = batches[skip:]
        loader = DataLoader(train_set, batch_sampler=batches, collate_fn=collate, num_workers=args.workers)
        sums: dict[str, float] = {}
        count = 0
        t0 = time.perf_counter()
        it = skip
        for batch in loader:
            # the seed a single process gives this batch (step k of rank r is its batch kW + r)
            gen.manual_seed(args.seed * 1_000_003 + global_iter * info.world_size + info.rank)
            loss, ep = model(batch, gen)
            opt.zero_grad()
            loss.backward()
            opt.step()
            it += 1
            global_iter += 1
            count += 1
            for k, v in ep.items():
                if k.startswith("loss/") or k in ("stage1_objectness_acc", "stage2_angle_acc", "stage2_angle_good"):
                    sums[k] = sums.get(k, 0.0) + float(v.detach() if torch.is_tensor(v) else v)
            if (global_iter % 10 == 0 or it == n_batches) and dist.is_main():
                el = time.perf_counter() - t0
                print(f"epoch {epoch} iter {it}/{n_batches} loss {sums['loss/overall_loss'] / count:.4f} "
                      f"(obj {sums['loss/stage1_objectness_loss'] / count:.3f} view "
                      f"{sums['loss/stage1_view_loss'] / count:.3f} "
                      f"grasp {sums['loss/stage2_grasp_loss'] / count:.3f}) "
                      f"lr {lr:g} {el / count:.2f} s/iter", flush=True)
            if global_iter % args.save_every == 0:
                save(epoch, it, float(loss.detach()))
            if args.max_iters and global_iter >= args.max_iters:
                stop = True
                break
        sums = dist.mean_over_ranks(sums, info)
        rec = dict(epoch=epoch, iters=count, global_iter=global_iter, lr=lr, seconds=time.perf_counter() - t0,
                   **{f"train_{k[5:] if k.startswith('loss/') else k}": v / max(count, 1) for k, v in sums.items()})
        finished = not stop or it == n_batches
        if args.bn_batches:
            recalibrate_batchnorm(net, train_set, args.bn_batches, args.batch_size,
                                  seed=args.seed * 7919 + epoch, device=device,
                                  max_stage2_seeds=args.max_stage2_seeds or None)
        if finished:
            save(epoch + 1, 0, rec.get("train_overall_loss", float("nan")))
        if dist.is_main():
            if val_set is not None and args.val_views:
                rec.update(evaluate(net, val_set, device, args.val_views, loss_options=loss_options))
            print(json.dumps(rec), flush=True)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            torch.save({"model_state_dict": net.state_dict(), "epoch": epoch + 1}, out / "graspnet_panda.tar")
        dist.barrier(info)
        if stop:
            if not finished:
                save(epoch, it, float(loss.detach()))
            break
    say(f"weights: {out / 'graspnet_panda.tar'} (model_state_dict, loadable by the detector)")
    dist.shutdown(info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
