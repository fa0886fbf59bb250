"""Label matching and the graspnet-baseline loss, on our GraspNet port.

Training forward (`train_forward`), as graspnet-baseline's GraspNet in training mode:
1. Stage 1 (backbone + ApproachNet) on the batch's clouds.
2. `process_grasp_labels`: every seed (fp2_xyz) takes the labels of its nearest grasp point
   of the same sample. Our labels are already on the camera frame's template grid
   (dataset.py), so no view re-indexing is needed here; view labels are the max score over
   angles and depths per view (baseline: batch_grasp_view_label).
3. `match_grasp_view_and_label`: the labels of each seed's predicted top view.
4. Stage 2 crops at the matched grasp points (baseline: batch_grasp_point) along the
   predicted top view's template rotation (identical to the baseline's transformed
   template, since our labels live in the camera's template grid), then OperationNet and
   ToleranceNet.

Loss (`get_loss`, graspnet-baseline models/loss.py): objectness CE on the seeds + view MSE
on object seeds + 0.2 x (score huber + angle CE + width huber / GRASP_MAX_WIDTH +
tolerance huber / GRASP_MAX_TOLERANCE), the grasp terms at the best-scoring angle of each
depth on object seeds whose best score > THRESH_BAD (angle_target "hard").

Documented variants:
- score target log(MU_MAX / mu) with the fixed MU_MAX = 1.2 of our levels (the baseline
  uses the batch maximum, which is 1.2 whenever a level-6 grasp is present);
- width target = physical contact width / 1.2, so decode (x1.2) gives the opening back;
- angle_target "soft": the angle CE and the grasp terms are taken against a distribution
  over all graspable angles, in proportion to their scores (_angle_targets);
- score_every_angle: the score head is taught at every angle and depth of an object seed;
- a seed counts for the view and grasp terms only if its nearest grasp point lies within
  `match_dist` (1.5 cm): seeds on object parts without visible grasp points (e.g. the
  unlabelled bottom rim) are not taught the labels of a far point.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from graspnet_train.labels import MU_LEVELS, MU_MAX, WIDTH_DECODE_SCALE
from graspnet_train.scenes import TOLERANCE_UNIT, WIDTH_UNIT

GRASP_MAX_WIDTH = 0.1
GRASP_MAX_TOLERANCE = 0.05
THRESH_GOOD = 0.7
THRESH_BAD = 0.1
GRASP_LOSS_WEIGHT = 0.2


def score_lut(device) -> torch.Tensor:
    lut = torch.zeros(len(MU_LEVELS) + 1, dtype=torch.float32, device=device)
    lut[1:] = torch.log(MU_MAX / torch.tensor(MU_LEVELS, dtype=torch.float32, device=device))
    return lut


def huber_loss(error: torch.Tensor, delta: float = 1.0) -> torch.Tensor:
    abs_error = torch.abs(error)
    quadratic = torch.clamp(abs_error, max=delta)
    linear = abs_error - quadratic
    return 0.5 * quadratic ** 2 + delta * linear


def process_grasp_labels(end_points: dict, batch: dict, match_dist: float = 0.015) -> dict:
    """Nearest grasp point per seed: batch_grasp_point (B,Ns,3), batch_grasp_view_label
    (B,Ns,V), the seed's full label tensors kept for match_grasp_view_and_label, and
    batch_grasp_matched (B,Ns) bool."""
    seeds = end_points["fp2_xyz"]
    B, Ns, _ = seeds.shape
    dev = seeds.device
    points, view_labels, matched, nn_idx = [], [], [], []
    for b in range(B):
        gp = batch["grasp_points"][b].to(dev)
        V = batch["grasp_view_score"][b].shape[1] if len(gp) else 300
        if len(gp) == 0:
            points.append(seeds[b].detach().clone())
            view_labels.append(torch.zeros(Ns, V, device=dev))
            matched.append(torch.zeros(Ns, dtype=torch.bool, device=dev))
            nn_idx.append(None)
            continue
        d = torch.cdist(seeds[b].detach(), gp)                      # (Ns, Np)
        dist, idx = d.min(dim=1)
        points.append(gp[idx])
        view_labels.append(batch["grasp_view_score"][b].to(dev)[idx])
        matched.append(dist < match_dist)
        nn_idx.append(idx)
    end_points["batch_grasp_point"] = torch.stack(points)
    end_points["batch_grasp_view_label"] = torch.stack(view_labels)
    end_points["batch_grasp_matched"] = torch.stack(matched)
    end_points["_nn_idx"] = nn_idx
    return end_points


def match_grasp_view_and_label(end_points: dict, batch: dict) -> dict:
    """Labels of each seed's predicted top view: batch_grasp_label (score target),
    batch_grasp_width (m, network target), batch_grasp_tolerance (m), all (B,Ns,A,D)."""
    top = end_points["grasp_top_view_inds"]                         # (B, Ns)
    B, Ns = top.shape
    dev = top.device
    lut = score_lut(dev)
    scores, widths, tols = [], [], []
    for b in range(B):
        idx = end_points["_nn_idx"][b]
        if idx is None:
            A, D = 12, 4
            z = torch.zeros(Ns, A, D, device=dev)
            scores.append(z), widths.append(z.clone()), tols.append(z.clone())
            continue
        tv = top[b].to(idx.device)
        lvl = batch["grasp_level"][b][idx.cpu(), tv.cpu()].to(dev).long()  # (Ns, A, D)
        w = batch["grasp_width"][b][idx.cpu(), tv.cpu()].to(dev).float() * WIDTH_UNIT
        t = batch["grasp_tolerance"][b][idx.cpu(), tv.cpu()].to(dev).float() * TOLERANCE_UNIT
        scores.append(lut[lvl])
        widths.append(w / WIDTH_DECODE_SCALE)
        tols.append(torch.where(lvl > 0, t, torch.zeros_like(t)))
    end_points["batch_grasp_label"] = torch.stack(scores)
    end_points["batch_grasp_width"] = torch.stack(widths)
    end_points["batch_grasp_tolerance"] = torch.stack(tols)
    return end_points


def select_stage2_seeds(end_points: dict, max_seeds: int, generator: torch.Generator | None = None
                        ) -> tuple[torch.Tensor, torch.Tensor]:
    """Seeds that take part in the grasp loss (object seeds with a matched grasp point),
    at most max_seeds per sample (random subset); (B, K) indices and a (B, K) validity
    mask (padding repeats seed 0 and is masked out)."""
    obj = (_seed_objectness(end_points) > 0) & end_points["batch_grasp_matched"]
    B, Ns = obj.shape
    cands = []
    for b in range(B):
        c = torch.nonzero(obj[b]).squeeze(1)
        if len(c) > max_seeds:
            c = c[torch.randperm(len(c), generator=generator)[:max_seeds].to(c.device)]
        cands.append(c)
    K = max(1, max(len(c) for c in cands))
    inds = torch.zeros(B, K, dtype=torch.long, device=obj.device)
    valid = torch.zeros(B, K, dtype=torch.bool, device=obj.device)
    for b, c in enumerate(cands):
        inds[b, :len(c)] = c
        valid[b, :len(c)] = True
    return inds, valid


def _gather_seeds(x: torch.Tensor, inds: torch.Tensor) -> torch.Tensor:
    """x (B, Ns, ...) -> (B, K, ...) at inds (B, K)."""
    shape = inds.shape + x.shape[2:]
    idx = inds.view(*inds.shape, *([1] * (x.dim() - 2))).expand(shape)
    return torch.gather(x, 1, idx)


def train_forward(net: nn.Module, batch: dict, device=None, match_dist: float = 0.015,
                  max_stage2_seeds: int | None = 256, generator: torch.Generator | None = None) -> dict:
    """The training graph (module docstring); returns end_points with predictions + labels.

    Variant for CPU budgets: Stage 2 runs only on the seeds the grasp loss can use (object
    seeds with a matched grasp point; the baseline runs it on all 1024 and masks the loss),
    at most max_stage2_seeds of them per cloud (None: all). Stage 2 predictions and the
    batch_grasp_* labels are then (B, K, ...) over those seeds; stage2_inds (B, K) says which
    and stage2_valid (B, K) marks padding.
    """
    device = device or next(net.parameters()).device
    pc = batch["point_clouds"].to(device)
    end_points = {"point_clouds": pc}
    end_points = net.view_estimator(end_points)
    end_points["objectness_label"] = batch["objectness_label"].to(device)
    end_points = process_grasp_labels(end_points, batch, match_dist)
    end_points = match_grasp_view_and_label(end_points, batch)
    Ns = end_points["fp2_xyz"].shape[1]
    if max_stage2_seeds is None:
        max_stage2_seeds = Ns
    inds, valid = select_stage2_seeds(end_points, max_stage2_seeds, generator)
    end_points["stage2_inds"], end_points["stage2_valid"] = inds, valid
    for k in ("batch_grasp_label", "batch_grasp_width", "batch_grasp_tolerance", "batch_grasp_point"):
        end_points[k] = _gather_seeds(end_points[k], inds)
    gen = net.grasp_generator
    vp_rot = _gather_seeds(end_points["grasp_top_view_rot"].detach(), inds)
    vp_features = gen.crop(end_points["batch_grasp_point"], end_points["input_xyz"], vp_rot)
    end_points = gen.operation(vp_features, end_points)
    end_points = gen.tolerance(vp_features, end_points)
    return end_points


def _seed_objectness(end_points: dict) -> torch.Tensor:
    fp2_inds = end_points["fp2_inds"].long()
    return torch.gather(end_points["objectness_label"], 1, fp2_inds)


def compute_objectness_loss(end_points: dict):
    label = _seed_objectness(end_points)
    score = end_points["objectness_score"]                          # (B, 2, Ns)
    loss = F.cross_entropy(score, label)
    pred = torch.argmax(score, 1)
    end_points["stage1_objectness_acc"] = (pred == label).float().mean()
    pos = pred == 1
    end_points["stage1_objectness_prec"] = (pred == label)[pos].float().mean() if pos.any() else torch.zeros(())
    end_points["stage1_objectness_recall"] = (pred == label)[label == 1].float().mean() \
        if (label == 1).any() else torch.zeros(())
    return loss, end_points


def compute_view_loss(end_points: dict):
    view_score = end_points["view_score"]                           # (B, Ns, V)
    view_label = end_points["batch_grasp_view_label"]
    V = view_label.shape[2]
    mask = (_seed_objectness(end_points) > 0) & end_points["batch_grasp_matched"]
    m = mask.unsqueeze(-1).expand(-1, -1, V)
    err = (view_score - view_label) ** 2
    loss = err[m].mean() if m.any() else view_score.sum() * 0
    pos_pred = (view_score >= THRESH_GOOD) & m
    pos_label = (view_label >= THRESH_GOOD) & m
    end_points["stage1_pos_view_pred_count"] = pos_pred.long().sum()
    end_points["stage1_pos_view_label_count"] = pos_label.long().sum()
    return loss, end_points


ANGLE_TARGETS = ("hard", "soft")


def _angle_targets(label: torch.Tensor, angle_target: str) -> torch.Tensor:
    """Target distribution over angles (B, K, A, D) from the score labels (B, K, A, D).

    hard: one-hot at the best angle (the baseline; ties go to the lowest index).
    soft: proportional to the score of every graspable angle (> THRESH_BAD). Why: on average
    2.3 of the 12 angles are good and a quarter of the seeds tie at the best, so the hard
    target teaches an arbitrary index among equals and penalises good angles as wrong.
    """
    if angle_target == "hard":
        return F.one_hot(torch.argmax(label, dim=2), label.shape[2]).permute(0, 1, 3, 2).float()
    if angle_target != "soft":
        raise ValueError(f"angle_target must be one of {ANGLE_TARGETS}, not {angle_target!r}")
    weight = torch.where(label > THRESH_BAD, label, torch.zeros_like(label))
    return weight / weight.sum(dim=2, keepdim=True).clamp_min(1e-6)


def compute_grasp_loss(end_points: dict, angle_target: str = "hard", score_every_angle: bool = False):
    """Stage-2 terms on object seeds with a graspable depth. Every term is the expectation
    over the angle target distribution (_angle_targets): with the hard target, the
    baseline's terms at the best angle; with the soft one, score, width and tolerance are
    also taught at every good angle, since decoding reads them at the predicted angle.

    score_every_angle: the score head is taught at every angle and depth of every object
    seed instead (bad ones towards 0), summed over angles, averaged over seeds x depths.
    Why: decoding ranks grasps by the score at the predicted angle and depth, which the
    baseline never teaches when that angle or depth is bad."""
    obj_mask = end_points["stage2_valid"]                           # (B, K): object, matched
    label = end_points["batch_grasp_label"]                         # (B, K, A, D)
    width = end_points["batch_grasp_width"]
    tol = end_points["batch_grasp_tolerance"]
    graspable = label.max(dim=2).values > THRESH_BAD                # (B, K, D)
    loss_mask = (obj_mask.unsqueeze(-1).expand_as(graspable) & graspable).float()
    denom = loss_mask.sum() + 1e-6
    q = _angle_targets(label, angle_target).transpose(1, 2)         # (B, A, K, D), as the heads

    def expected(per_angle: torch.Tensor) -> torch.Tensor:          # (B, A, K, D) -> scalar
        return torch.sum((q * per_angle).sum(1) * loss_mask) / denom

    score_err = huber_loss(end_points["grasp_score_pred"] - label.transpose(1, 2), 1.0)
    if score_every_angle:
        seeds = obj_mask[:, None, :, None].float()                  # (B, 1, K, 1)
        score_loss = torch.sum(score_err * seeds) / (seeds.sum() * label.shape[3] + 1e-6)
    else:
        score_loss = expected(score_err)
    angle_loss = expected(-F.log_softmax(end_points["grasp_angle_cls_pred"], dim=1))
    width_err = (end_points["grasp_width_pred"] - width.transpose(1, 2)) / GRASP_MAX_WIDTH
    width_loss = expected(huber_loss(width_err, 1.0))
    tol_err = (end_points["grasp_tolerance_pred"] - tol.transpose(1, 2)) / GRASP_MAX_TOLERANCE
    tol_loss = expected(huber_loss(tol_err, 1.0))

    pred_cls = torch.argmax(end_points["grasp_angle_cls_pred"], 1, keepdim=True)   # (B, 1, K, D)
    best = torch.argmax(label, dim=2).unsqueeze(1)
    end_points["stage2_angle_acc"] = ((pred_cls == best).squeeze(1).float() * loss_mask).sum() / denom
    pred_good = torch.gather(label.transpose(1, 2), 1, pred_cls).squeeze(1) > THRESH_BAD
    end_points["stage2_angle_good"] = (pred_good.float() * loss_mask).sum() / denom

    end_points["loss/stage2_grasp_score_loss"] = score_loss
    end_points["loss/stage2_grasp_angle_class_loss"] = angle_loss
    end_points["loss/stage2_width_loss"] = width_loss
    end_points["loss/stage2_tolerance_loss"] = tol_loss
    end_points["stage2_graspable_seeds"] = loss_mask.sum()
    return score_loss + angle_loss + width_loss + tol_loss, end_points


def get_loss(end_points: dict, angle_target: str = "hard", score_every_angle: bool = False):
    obj_loss, end_points = compute_objectness_loss(end_points)
    view_loss, end_points = compute_view_loss(end_points)
    grasp_loss, end_points = compute_grasp_loss(end_points, angle_target, score_every_angle)
    loss = obj_loss + view_loss + GRASP_LOSS_WEIGHT * grasp_loss
    end_points["loss/stage1_objectness_loss"] = obj_loss
    end_points["loss/stage1_view_loss"] = view_loss
    end_points["loss/stage2_grasp_loss"] = grasp_loss
    end_points["loss/overall_loss"] = loss
    return loss, end_points
