"""PointNet++ backbone of graspnet-baseline (4 SA + 2 FP layers), channels-last inside.

Parameter names and shapes equal the official ``Pointnet2Backbone`` (``saK.mlp_module``,
``fpK.mlp``, ``layerI.conv`` / ``layerI.bn.bn``), so its checkpoints load unchanged.
Internally features are kept as (rows, channels) and each 1x1 conv + BatchNorm is run as
one ``addmm`` with BN folded into the weights (eval mode): the same function up to float
rounding, and about twice as fast as Conv2d on NCHW tensors on a CPU.

A set abstraction with input features also splits its first layer,
W [xyz; f] = W_xyz xyz + W_f f: the feature half is applied once per source point and the
products are gathered into the groups, instead of multiplying each point's features again in
every group it falls in (SA2: 2048 rows instead of 32768; a fifth of the backbone's
multiply-accumulates). ``concatenated_first_layers()`` runs the unsplit layer, for tests
and for the benchmark's reference path.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import torch
import torch.nn as nn
import torch.nn.functional as F

from graspnet_ros.model import point_ops

# Rows per matmul chunk: 2048 rows x 256 channels (2 MiB) stays in L2/L3; 32768 did not and
# cost ~35% more CPU in the SA1 MLP. Each row's result does not depend on the chunking
# (outputs bit-identical, checked on the benchmark cloud).
_ROW_CHUNK = 2048

_split_first = True


@contextmanager
def concatenated_first_layers() -> Iterator[None]:
    """Within the block, set abstractions multiply the concatenated [xyz; features] rows
    (the official formulation) instead of splitting their first layer."""
    global _split_first
    before, _split_first = _split_first, False
    try:
        yield
    finally:
        _split_first = before


class _BN(nn.Module):
    """Holds ``bn`` (BatchNorm2d) so the state_dict key reads ``...bn.bn.weight``."""

    def __init__(self, channels: int):
        super().__init__()
        self.bn = nn.BatchNorm2d(channels)


class _ConvBNReLU(nn.Module):
    """1x1 Conv2d (no bias) + BatchNorm + ReLU, the ``pt_utils.Conv2d`` layer."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, kernel_size=1, bias=False)
        self.bn = _BN(cout)
        nn.init.kaiming_normal_(self.conv.weight)
        nn.init.constant_(self.bn.bn.weight, 1.0)
        nn.init.constant_(self.bn.bn.bias, 0.0)

    def folded(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(W, b) of the eval-mode affine map: relu(x @ W.T + b) == layer(x)."""
        bn = self.bn.bn
        scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
        w = self.weight_rows() * scale[:, None]
        b = bn.bias - bn.running_mean * scale
        return w, b

    def weight_rows(self) -> torch.Tensor:
        """The 1x1 convolution's weight as (Cout, Cin)."""
        return self.conv.weight.reshape(self.conv.out_channels, -1)

    def train_bn_relu(self, y: torch.Tensor) -> torch.Tensor:
        """Training-mode BatchNorm (batch statistics, running ones updated) and ReLU of the
        convolution's output rows y (L, Cout)."""
        bn = self.bn.bn
        y = F.batch_norm(y, bn.running_mean, bn.running_var, bn.weight, bn.bias, True,
                         bn.momentum if bn.momentum is not None else 0.1, bn.eps)
        return F.relu(y)

    def forward_rows(self, x: torch.Tensor) -> torch.Tensor:
        """(L, Cin) -> (L, Cout)."""
        if self.training:
            return self.train_bn_relu(x @ self.weight_rows().t())
        w, b = self.folded()
        return torch.addmm(b, x, w.t()).relu_()


class SharedMLP(nn.Module):
    """Stack of 1x1 conv + BN + ReLU layers named ``layer0..layerK`` (the last has ReLU too)."""

    def __init__(self, channels: list[int]):
        super().__init__()
        for i in range(len(channels) - 1):
            self.add_module(f"layer{i}", _ConvBNReLU(channels[i], channels[i + 1]))
        self.out_channels = channels[-1]

    def layers(self) -> list[_ConvBNReLU]:
        return list(self.children())  # type: ignore[return-value]

    def forward_rows(self, x: torch.Tensor) -> torch.Tensor:
        """(L, Cin) -> (L, Cout); chunked over rows."""
        layers = self.layers()
        if self.training or x.shape[0] <= _ROW_CHUNK:
            for layer in layers:
                x = layer.forward_rows(x)
            return x
        params = [layer.folded() for layer in layers]
        out = x.new_empty(x.shape[0], self.out_channels)
        for s in range(0, x.shape[0], _ROW_CHUNK):
            h = x[s : s + _ROW_CHUNK]
            for w, b in params:
                h = torch.addmm(b, h, w.t()).relu_()
            out[s : s + _ROW_CHUNK] = h
        return out

    def forward_grouped_max(self, x: torch.Tensor, group: int) -> torch.Tensor:
        """(G*group, Cin) -> (G, Cout): MLP then max over each run of ``group`` rows."""
        layers = self.layers()
        G = x.shape[0] // group
        if self.training:
            h = x
            for layer in layers:
                h = layer.forward_rows(h)
            return self.train_group_max(h, group)
        return self._grouped_max([layer.folded() for layer in layers], lambda r: x[r], G, group)

    @staticmethod
    def train_group_max(h: torch.Tensor, group: int) -> torch.Tensor:
        """(G*group, C) -> (G, C), differentiable. max(dim) backpropagates through one index
        per group; amax's backward builds an equality mask over every row (a training step
        takes 0.88 as long: bench_train_step.py)."""
        return h.reshape(h.shape[0] // group, group, -1).max(dim=1).values

    def forward_grouped_max_split(self, rel_xyz: torch.Tensor, features: torch.Tensor,
                                  idx: torch.Tensor) -> torch.Tensor:
        """rel_xyz (B,M,S,3), source features (B,N,C), group indices idx (B,M,S) -> (B*M, Cout),
        equal up to float rounding to forward_grouped_max on the rows [rel_xyz; features[idx]]
        (in training mode too: the same linear map feeds the batch norm): the first layer's
        feature half is applied to the N source rows once, and each group gathers those
        products."""
        B, N, C = features.shape
        flat, rel = point_ops.batch_rows(idx, N), rel_xyz.reshape(-1, 3)
        layers = self.layers()
        G, S = B * idx.shape[1], idx.shape[2]
        if self.training:
            w0 = layers[0].weight_rows()
            y = (features.reshape(B * N, C) @ w0[:, 3:].t()).index_select(0, flat)
            h = layers[0].train_bn_relu(torch.addmm(y, rel, w0[:, :3].t()))
            for layer in layers[1:]:
                h = layer.forward_rows(h)
            return self.train_group_max(h, S)
        params = [layer.folded() for layer in layers]
        w0, b0 = params[0]
        table = torch.addmm(b0, features.reshape(B * N, C), w0[:, 3:].t())      # (B*N, C0)
        w_xyz = w0[:, :3].t()

        def first_layer(r: slice) -> torch.Tensor:
            return torch.addmm(table.index_select(0, flat[r]), rel[r], w_xyz).relu_()

        return self._grouped_max(params[1:], first_layer, G, S)

    def _grouped_max(self, params: list[tuple[torch.Tensor, torch.Tensor]],
                     rows: Callable[[slice], torch.Tensor], G: int, group: int) -> torch.Tensor:
        """The eval-mode layers (W, b) on the G*group input rows that rows(slice) gives, then
        the max over each group; chunked over groups so a chunk's activations stay in cache."""
        out = torch.empty(G, self.out_channels, dtype=params[-1][0].dtype,
                          device=params[-1][0].device)
        gchunk = max(1, _ROW_CHUNK // group)
        for s in range(0, G, gchunk):
            h = rows(slice(s * group, (s + gchunk) * group))
            for w, b in params:
                h = torch.addmm(b, h, w.t()).relu_()
            out[s : s + gchunk] = h.reshape(-1, group, self.out_channels).amax(dim=1)
        return out


class SetAbstraction(nn.Module):
    """``PointnetSAModuleVotes`` with use_xyz and normalize_xyz: FPS, ball query, MLP, max."""

    def __init__(self, npoint: int, radius: float, nsample: int, mlp: list[int]):
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.mlp_module = SharedMLP([mlp[0] + 3] + mlp[1:])

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """xyz (B,N,3), features (B,N,C) channels-last or None ->
        new_xyz (B,npoint,3), new_features (B,npoint,Cout), fps indices (B,npoint)."""
        B = xyz.shape[0]
        inds = point_ops.furthest_point_sample(xyz, self.npoint).to(xyz.device)
        new_xyz = point_ops.gather_points(xyz, inds)
        idx = point_ops.ball_query(self.radius, self.nsample, xyz, new_xyz)  # (B,M,S)
        grouped_xyz = point_ops.gather_points(xyz, idx) - new_xyz.unsqueeze(2)
        grouped_xyz = grouped_xyz / self.radius
        M, S = idx.shape[1], idx.shape[2]
        if features is not None and _split_first:
            new_features = self.mlp_module.forward_grouped_max_split(grouped_xyz, features, idx)
            return new_xyz, new_features.reshape(B, M, -1), inds
        if features is not None:
            grouped = torch.cat([grouped_xyz, point_ops.gather_points(features, idx)], dim=-1)
        else:
            grouped = grouped_xyz
        rows = grouped.reshape(B * M * S, -1)
        new_features = self.mlp_module.forward_grouped_max(rows, S).reshape(B, M, -1)
        return new_xyz, new_features, inds


class FeaturePropagation(nn.Module):
    """``PointnetFPModule``: inverse-distance three-NN interpolation, concat, MLP."""

    def __init__(self, mlp: list[int]):
        super().__init__()
        self.mlp = SharedMLP(mlp)

    def forward(self, unknown: torch.Tensor, known: torch.Tensor, unknown_feats: torch.Tensor,
                known_feats: torch.Tensor) -> torch.Tensor:
        """unknown (B,n,3), known (B,m,3), feats channels-last -> (B,n,Cout)."""
        dist, idx = point_ops.three_nn(unknown, known)
        recip = 1.0 / (dist + 1e-8)
        weight = recip / torch.sum(recip, dim=2, keepdim=True)
        B, n, _ = idx.shape
        g = point_ops.gather_points(known_feats, idx)  # (B,n,3,C)
        interp = weight[..., 0:1] * g[:, :, 0] + weight[..., 1:2] * g[:, :, 1] + weight[..., 2:3] * g[:, :, 2]
        x = torch.cat([interp, unknown_feats], dim=-1)
        return self.mlp.forward_rows(x.reshape(B * n, -1)).reshape(B, n, -1)


class Pointnet2Backbone(nn.Module):
    """SA1 2048/0.04/64, SA2 1024/0.1/32, SA3 512/0.2/16, SA4 256/0.3/16, FP to SA2."""

    def __init__(self, input_feature_dim: int = 0):
        super().__init__()
        self.sa1 = SetAbstraction(2048, 0.04, 64, [input_feature_dim, 64, 64, 128])
        self.sa2 = SetAbstraction(1024, 0.1, 32, [128, 128, 128, 256])
        self.sa3 = SetAbstraction(512, 0.2, 16, [256, 128, 128, 256])
        self.sa4 = SetAbstraction(256, 0.3, 16, [256, 128, 128, 256])
        self.fp1 = FeaturePropagation([256 + 256, 256, 256])
        self.fp2 = FeaturePropagation([256 + 256, 256, 256])

    def forward(self, pointcloud: torch.Tensor, end_points: dict | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, dict]:
        """pointcloud (B,N,3+C) -> seed features (B,256,1024) channel-first like the
        official module, seed xyz (B,1024,3), end_points (official keys; *_features are
        channel-first (B,C,K))."""
        end_points = {} if end_points is None else end_points
        xyz = pointcloud[..., 0:3].contiguous()
        features = pointcloud[..., 3:].contiguous() if pointcloud.shape[-1] > 3 else None
        end_points["input_xyz"] = xyz
        end_points["input_features"] = None if features is None else features.transpose(1, 2)

        feats = {}
        for name in ("sa1", "sa2", "sa3", "sa4"):
            xyz, features, inds = getattr(self, name)(xyz, features)
            end_points[f"{name}_inds"] = inds
            end_points[f"{name}_xyz"] = xyz
            feats[name] = features
            end_points[f"{name}_features"] = features.transpose(1, 2)

        f = self.fp1(end_points["sa3_xyz"], end_points["sa4_xyz"], feats["sa3"], feats["sa4"])
        f = self.fp2(end_points["sa2_xyz"], end_points["sa3_xyz"], feats["sa2"], f)
        end_points["fp2_features"] = f.transpose(1, 2)
        end_points["fp2_xyz"] = end_points["sa2_xyz"]
        num_seed = end_points["fp2_xyz"].shape[1]
        end_points["fp2_inds"] = end_points["sa1_inds"][:, 0:num_seed]
        return end_points["fp2_features"], end_points["fp2_xyz"], end_points
