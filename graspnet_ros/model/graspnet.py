"""GraspNet-baseline two-stage network (ApproachNet, CloudCrop, OperationNet, ToleranceNet).

Module and parameter names follow the official ``models/graspnet.py`` and
``models/modules.py`` (``view_estimator.backbone``, ``view_estimator.vpmodule``,
``grasp_generator.crop|operation|tolerance``), so ``state_dict()`` has exactly the 162
tensors of the released checkpoints. ``forward`` fills an ``end_points`` dict with the
official keys and layouts (channel-first where the official code is).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from graspnet_ros.model import point_ops
from graspnet_ros.model.backbone import Pointnet2Backbone, SharedMLP

NUM_VIEW = 300
NUM_ANGLE = 12
NUM_DEPTH = 4
CYLINDER_RADIUS = 0.05  # m
HMIN = -0.02  # m, local x lower bound of the crop cylinder
HMAX_LIST = (0.01, 0.02, 0.03, 0.04)  # m, one crop per depth class
CROP_NSAMPLE = 64


def generate_grasp_views(num_view: int = NUM_VIEW) -> torch.Tensor:
    """Fibonacci-lattice unit view vectors (num_view, 3) float32, the official template.

    Computed in float64 and cast, as ``loss_utils.generate_grasp_views`` does.
    """
    phi = (np.sqrt(5) - 1) / 2
    i = np.arange(num_view, dtype=np.float64)
    z = (2 * i + 1) / num_view - 1
    x = np.sqrt(1 - z**2) * np.cos(2 * i * np.pi * phi)
    y = np.sqrt(1 - z**2) * np.sin(2 * i * np.pi * phi)
    return torch.from_numpy(np.stack([x, y, z], axis=1).astype(np.float32))


def batch_viewpoint_params_to_matrix(towards: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotations (K,3,3) from approach vectors (K,3) and in-plane angles (K,) in radians.

    Column 0 is the normalised approach, column 1 the closing axis
    normalise([-a_y, a_x, 0]) (or [0,1,0] when that is zero), column 2 their cross
    product; the result is ``[x y z] @ Rx(angle)``.
    """
    axis_x = towards
    ones = torch.ones(axis_x.shape[0], dtype=axis_x.dtype, device=axis_x.device)
    zeros = torch.zeros_like(ones)
    axis_y = torch.stack([-axis_x[:, 1], axis_x[:, 0], zeros], dim=-1)
    mask_y = torch.norm(axis_y, dim=-1) == 0
    axis_y[mask_y, 1] = 1
    axis_x = axis_x / torch.norm(axis_x, dim=-1, keepdim=True)
    axis_y = axis_y / torch.norm(axis_y, dim=-1, keepdim=True)
    axis_z = torch.cross(axis_x, axis_y, dim=-1)
    sin, cos = torch.sin(angle), torch.cos(angle)
    r1 = torch.stack([ones, zeros, zeros, zeros, cos, -sin, zeros, sin, cos], dim=-1).reshape(-1, 3, 3)
    r2 = torch.stack([axis_x, axis_y, axis_z], dim=-1)
    return torch.matmul(r2, r1)


def _conv1d_rows(conv: nn.Conv1d, x: torch.Tensor) -> torch.Tensor:
    """A 1x1 Conv1d applied to rows: (L, Cin) -> (L, Cout)."""
    return F.linear(x, conv.weight.squeeze(-1), conv.bias)


def _bn_rows(bn: nn.BatchNorm1d, x: torch.Tensor) -> torch.Tensor:
    """BatchNorm1d on rows (L, C), eval or train semantics of the module."""
    return F.batch_norm(x, bn.running_mean, bn.running_var, bn.weight, bn.bias, bn.training,
                        bn.momentum if bn.momentum is not None else 0.1, bn.eps)


class _Head3(nn.Module):
    """conv1+bn1+relu, conv2+bn2+relu, conv3: the shape shared by the three heads."""

    def __init__(self, cin: int, c1: int, c2: int, cout: int):
        super().__init__()
        self.conv1 = nn.Conv1d(cin, c1, 1)
        self.conv2 = nn.Conv1d(c1, c2, 1)
        self.conv3 = nn.Conv1d(c2, cout, 1)
        self.bn1 = nn.BatchNorm1d(c1)
        self.bn2 = nn.BatchNorm1d(c2)

    def rows(self, x: torch.Tensor) -> torch.Tensor:
        """(L, cin) -> (L, cout)."""
        x = F.relu(_bn_rows(self.bn1, _conv1d_rows(self.conv1, x)))
        x = F.relu(_bn_rows(self.bn2, _conv1d_rows(self.conv2, x)))
        return _conv1d_rows(self.conv3, x)


class ApproachNet(_Head3):
    """Objectness (2) + view scores (num_view) per seed; picks the best view."""

    def __init__(self, num_view: int = NUM_VIEW, seed_feature_dim: int = 256):
        super().__init__(seed_feature_dim, seed_feature_dim, 2 + num_view, 2 + num_view)
        self.num_view = num_view
        self.register_buffer("_views", generate_grasp_views(num_view), persistent=False)

    def forward(self, seed_xyz: torch.Tensor, seed_features: torch.Tensor, end_points: dict) -> dict:
        """seed_xyz (B,S,3), seed_features (B,256,S) -> end_points with objectness_score
        (B,2,S), view_score (B,S,V), grasp_top_view_{inds,score,xyz,rot}."""
        B, S, _ = seed_xyz.shape
        out = self.rows(seed_features.transpose(1, 2).reshape(B * S, -1)).reshape(B, S, -1)
        end_points["objectness_score"] = out[:, :, :2].transpose(1, 2).contiguous()
        view_score = out[:, :, 2 : 2 + self.num_view].contiguous()
        end_points["view_score"] = view_score
        top_view_scores, top_view_inds = torch.max(view_score, dim=2)
        vp_xyz = self._views.to(seed_xyz.dtype)[top_view_inds]  # (B,S,3)
        flat = vp_xyz.reshape(-1, 3)
        angle = torch.zeros(flat.shape[0], dtype=flat.dtype, device=flat.device)
        vp_rot = batch_viewpoint_params_to_matrix(-flat, angle).reshape(B, S, 3, 3)
        end_points["grasp_top_view_inds"] = top_view_inds
        end_points["grasp_top_view_score"] = top_view_scores
        end_points["grasp_top_view_xyz"] = vp_xyz
        end_points["grasp_top_view_rot"] = vp_rot
        return end_points


class CloudCrop(nn.Module):
    """Cylinder crops at 4 depths around each seed, aligned to its approach, MLP + max.

    The four depth groups of one seed share most points, and the per-point MLP input
    (the rotated offset) depends only on (seed, point); max-pooling ignores repeats. So
    the MLP runs once per distinct (seed, point) of the union of the four groups and each
    group's max is assembled from per-membership-pattern maxima: the same numbers as the
    official 4 x 64 evaluation per seed, at a fraction of the work.
    """

    def __init__(self, nsample: int = CROP_NSAMPLE, seed_feature_dim: int = 3,
                 cylinder_radius: float = CYLINDER_RADIUS, hmin: float = HMIN,
                 hmax_list: tuple[float, ...] = HMAX_LIST):
        super().__init__()
        self.nsample = nsample
        self.cylinder_radius = cylinder_radius
        self.hmin = hmin
        self.hmax_list = tuple(hmax_list)
        self.mlps = SharedMLP([seed_feature_dim, 64, 128, 256])

    def forward(self, seed_xyz: torch.Tensor, pointcloud: torch.Tensor, vp_rot: torch.Tensor) -> torch.Tensor:
        """seed_xyz (B,S,3), pointcloud (B,N,3), vp_rot (B,S,3,3) -> (B,256,S,num_depth)."""
        B, S, _ = seed_xyz.shape
        idx = point_ops.cylinder_query(self.cylinder_radius, self.hmin, list(self.hmax_list),
                                       self.nsample, pointcloud, seed_xyz, vp_rot)  # (B,S,D,ns)
        outs = []
        for b in range(B):
            if self.training:
                outs.append(self._dense(pointcloud[b], seed_xyz[b], vp_rot[b], idx[b]))
            else:
                outs.append(self._dedup(pointcloud[b], seed_xyz[b], vp_rot[b], idx[b]))
        feat = torch.stack(outs, 0)  # (B,S,D,256)
        return feat.permute(0, 3, 1, 2).contiguous()

    def _local(self, pts: torch.Tensor, seeds: torch.Tensor, rot: torch.Tensor,
               seed_of: torch.Tensor, point_of: torch.Tensor) -> torch.Tensor:
        """Grouped offsets rotated into the seed point's grasp frame: (p - c) @ R, rows (K,3)."""
        off = pts[point_of] - seeds[seed_of]
        return torch.bmm(off.unsqueeze(1), rot[seed_of]).squeeze(1)

    def _dense(self, pts, seeds, rot, idx) -> torch.Tensor:
        S, D, ns = idx.shape
        seed_of = torch.arange(S, device=idx.device).repeat_interleave(D * ns)
        rows = self._local(pts, seeds, rot, seed_of, idx.reshape(-1))
        return self.mlps.forward_grouped_max(rows, ns).reshape(S, D, -1)

    def _dedup(self, pts, seeds, rot, idx) -> torch.Tensor:
        S, D, ns = idx.shape
        N = pts.shape[0]
        dev = idx.device
        seed_ids = torch.arange(S, device=dev).view(S, 1, 1).expand(S, D, ns)
        depth_ids = torch.arange(D, device=dev).view(1, D, 1).expand(S, D, ns)
        pair = (seed_ids * N + idx).reshape(-1)
        # membership bit-pattern of each distinct (seed, point) over the D groups
        pd = torch.unique(pair * D + depth_ids.reshape(-1))
        pair_u, inv = torch.unique(pd // D, return_inverse=True)
        bits = torch.zeros(pair_u.shape[0], dtype=torch.long, device=dev)
        bits.scatter_add_(0, inv, torch.bitwise_left_shift(torch.ones_like(pd), pd % D))
        seed_of = pair_u // N
        point_of = pair_u % N
        feats = self.mlps.forward_rows(self._local(pts, seeds, rot, seed_of, point_of))
        C = feats.shape[1]
        npat = 1 << D
        # ReLU outputs are >= 0 and every group holds at least one row, so 0 is a
        # neutral start for the maxima.
        seg = torch.zeros(S * npat, C, dtype=feats.dtype, device=dev)
        seg.scatter_reduce_(0, (seed_of * npat + bits).unsqueeze(1).expand(-1, C), feats,
                            reduce="amax", include_self=True)
        seg = seg.view(S, npat, C)
        out = []
        pats = torch.arange(npat, device=dev)
        for d in range(D):
            members = ((pats >> d) & 1).bool()
            out.append(seg[:, members].amax(dim=1))
        return torch.stack(out, dim=1)  # (S,D,C)


class OperationNet(_Head3):
    """Per (seed, depth): 12 scores, 12 angle-class logits, 12 widths."""

    def __init__(self, num_angle: int = NUM_ANGLE, num_depth: int = NUM_DEPTH):
        super().__init__(256, 128, 128, 3 * num_angle)
        self.num_angle, self.num_depth = num_angle, num_depth

    def forward(self, vp_features: torch.Tensor, end_points: dict) -> dict:
        B, _, S, D = vp_features.shape
        rows = vp_features.permute(0, 2, 3, 1).reshape(B * S * D, -1)
        out = self.rows(rows).reshape(B, S, D, -1).permute(0, 3, 1, 2)  # (B,36,S,D)
        A = self.num_angle
        end_points["grasp_score_pred"] = out[:, 0:A]
        end_points["grasp_angle_cls_pred"] = out[:, A : 2 * A]
        end_points["grasp_width_pred"] = out[:, 2 * A : 3 * A]
        return end_points


class ToleranceNet(_Head3):
    """Per (seed, depth): 12 tolerance regressions."""

    def __init__(self, num_angle: int = NUM_ANGLE, num_depth: int = NUM_DEPTH):
        super().__init__(256, 128, 128, num_angle)

    def forward(self, vp_features: torch.Tensor, end_points: dict) -> dict:
        B, _, S, D = vp_features.shape
        rows = vp_features.permute(0, 2, 3, 1).reshape(B * S * D, -1)
        end_points["grasp_tolerance_pred"] = self.rows(rows).reshape(B, S, D, -1).permute(0, 3, 1, 2)
        return end_points


class GraspNetStage1(nn.Module):
    def __init__(self, input_feature_dim: int = 0, num_view: int = NUM_VIEW):
        super().__init__()
        self.backbone = Pointnet2Backbone(input_feature_dim)
        self.vpmodule = ApproachNet(num_view, 256)

    def forward(self, end_points: dict) -> dict:
        seed_features, seed_xyz, end_points = self.backbone(end_points["point_clouds"], end_points)
        return self.vpmodule(seed_xyz, seed_features, end_points)


class GraspNetStage2(nn.Module):
    def __init__(self, num_angle: int = NUM_ANGLE, num_depth: int = NUM_DEPTH,
                 cylinder_radius: float = CYLINDER_RADIUS, hmin: float = HMIN,
                 hmax_list: tuple[float, ...] = HMAX_LIST):
        super().__init__()
        self.crop = CloudCrop(CROP_NSAMPLE, 3, cylinder_radius, hmin, hmax_list)
        self.operation = OperationNet(num_angle, num_depth)
        self.tolerance = ToleranceNet(num_angle, num_depth)

    def forward(self, end_points: dict, seeds: torch.Tensor | None = None) -> dict:
        """seeds (B, S) bool: run the crop and heads for these seeds only, 0 for the others
        (decoding drops them; each seed's outputs do not depend on the other seeds)."""
        if seeds is None:
            vp_features = self.crop(end_points["fp2_xyz"], end_points["input_xyz"],
                                    end_points["grasp_top_view_rot"])
            end_points = self.operation(vp_features, end_points)
            return self.tolerance(vp_features, end_points)
        parts = [self._selected(end_points, b, seeds[b]) for b in range(seeds.shape[0])]
        for key in parts[0]:
            end_points[key] = torch.stack([part[key] for part in parts], 0)
        return end_points

    def _selected(self, end_points: dict, b: int, keep: torch.Tensor) -> dict:
        """Stage-2 outputs of cloud b, computed for the seeds in `keep` (S,) and scattered
        into zero tensors of the full (C, S, D) layouts."""
        sub = {"fp2_xyz": end_points["fp2_xyz"][b : b + 1, keep],
               "input_xyz": end_points["input_xyz"][b : b + 1],
               "grasp_top_view_rot": end_points["grasp_top_view_rot"][b : b + 1, keep]}
        A, D = self.operation.num_angle, self.operation.num_depth
        zeros = end_points["fp2_xyz"].new_zeros(A, keep.shape[0], D)
        keys = ("grasp_score_pred", "grasp_angle_cls_pred", "grasp_width_pred", "grasp_tolerance_pred")
        if not keep.any():
            return {key: zeros.clone() for key in keys}
        sub = self.forward(sub)
        out = {}
        for key in keys:
            out[key] = zeros.clone()
            out[key][:, keep] = sub[key][0]                              # (A, kept, D)
        return out


class GraspNet(nn.Module):
    """Inference graph of graspnet-baseline: ``end_points = net({'point_clouds': (B,N,3)})``.

    Training-time label matching (``process_grasp_labels``) is not part of this port.
    """

    def __init__(self, input_feature_dim: int = 0, num_view: int = NUM_VIEW, num_angle: int = NUM_ANGLE,
                 num_depth: int = NUM_DEPTH, cylinder_radius: float = CYLINDER_RADIUS, hmin: float = HMIN,
                 hmax_list: tuple[float, ...] = HMAX_LIST):
        super().__init__()
        self.view_estimator = GraspNetStage1(input_feature_dim, num_view)
        self.grasp_generator = GraspNetStage2(num_angle, num_depth, cylinder_radius, hmin, hmax_list)

    def forward(self, end_points: dict | torch.Tensor) -> dict:
        """Both stages on every seed, as the official network. The detector runs them one at a
        time, stage 2 only on the seeds it decodes (GraspNetStage2.forward's ``seeds``)."""
        if isinstance(end_points, torch.Tensor):
            end_points = {"point_clouds": end_points}
        end_points = self.view_estimator(end_points)
        return self.grasp_generator(end_points)
