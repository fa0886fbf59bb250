"""Point-cloud operators of PointNet++/GraspNet in pure PyTorch, index-exact with the CUDA ops.

Every operator reproduces the index semantics of the compiled extension of
graspnet-baseline (``pointnet2/_ext_src``), so that with the same weights and input the
network produces the same groups and therefore the same outputs:

* farthest point sampling starts at index 0, never selects a point with ``|p|^2 <= 1e-3``
  (those keep their initial distance and are skipped), and breaks exact distance ties the
  way the kernel's thread-strided scan and shared-memory max reduction do;
* ball and cylinder queries return the first ``nsample`` hits in point-index order, pad
  the remainder with the first hit, and return index 0 everywhere when nothing is hit;
* three-NN returns the three smallest squared distances in ascending order (ties to the
  lower index) and the Euclidean distance, as the Python wrapper takes ``sqrt``.

Distances are computed from explicit coordinate differences in the kernel's order
(``dx*dx + dy*dy + dz*dz`` in float32), never with the ``|a|^2 + |b|^2 - 2ab`` expansion,
which would move points across the query radius. Large query x point products are split
into spatial tiles (Morton-ordered blocks of centres, each compared only with the points
inside the block's bounding box grown by the query's reach), so no full ``M x N`` matrix
is ever built on the CPU. On an accelerator the queries test every pair, in chunks of
centres, on the device (``_first_hits_device``), with the same float32 operations.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import numpy as np
import torch

from graspnet_ros.model import compiled_loops
from ros_common.columns import column_max, column_min, rows_in_box

__all__ = [
    "furthest_point_sample",
    "gather_points",
    "ball_query",
    "cylinder_query",
    "group_points",
    "three_nn",
    "three_interpolate",
    "first_hits",
]

# Whether the CPU paths of furthest_point_sample and the queries run the compiled loops
# (compiled_loops) or the numpy ones they are tested against; see numpy_loops().
_compiled = True


@contextlib.contextmanager
def numpy_loops() -> Iterator[None]:
    """Runs furthest_point_sample, ball_query and cylinder_query on the CPU through their
    numpy loops within the block: the same indices, for tests and for benchmarks of the
    old path."""
    global _compiled
    before, _compiled = _compiled, False
    try:
        yield
    finally:
        _compiled = before


# Pair count below which a query is done by plain chunked brute force (no tiling).
_BRUTE_FORCE_PAIRS = 4_000_000
# Centres per spatial tile of a tiled query.
_TILE_CENTRES = 64
# Centres per tile of the compiled queries: their candidate boxes cost little to build.
_COMPILED_TILE_CENTRES = 32


# --------------------------------------------------------------------------------------
# farthest point sampling
# --------------------------------------------------------------------------------------
def _fps_block_size(n: int) -> int:
    """Threads per block the CUDA wrapper launches for ``n`` points (``opt_n_threads``)."""
    if n < 1:
        return 1
    pow_2 = int(math.log(float(n)) / math.log(2.0))
    return max(min(1 << pow_2, 512), 1)


def _bit_reverse(values: np.ndarray, bits: int) -> np.ndarray:
    out = np.zeros_like(values)
    for b in range(bits):
        out |= ((values >> b) & 1) << (bits - 1 - b)
    return out


def _fps_priority_order(n: int) -> np.ndarray:
    """Point order in which "first maximum" equals the CUDA kernel's tie-break.

    Thread ``t = k % T`` scans its points in ascending ``k`` and keeps the first strict
    maximum; the shared-memory tree reduction keeps the lower slot on ties, which after
    all halvings means the thread whose bit-reversed id is smallest wins. Sorting points
    by ``(bitrev(k % T), k)`` therefore makes a plain first-argmax pick the same point.
    """
    block = _fps_block_size(n)
    bits = block.bit_length() - 1
    k = np.arange(n, dtype=np.int64)
    key = _bit_reverse(k % block, bits) * n + k
    return np.argsort(key, kind="stable")


def furthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """Farthest point sampling, index-exact with ``furthest_point_sampling_kernel``.

    Args:
        xyz: (B, N, 3) float32 coordinates (metres).
        npoint: number of points to select.
    Returns:
        (B, npoint) int64 indices into N; the first is always 0.
    """
    if xyz.dim() != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"xyz must be (B, N, 3), got {tuple(xyz.shape)}")
    B, N, _ = xyz.shape
    if npoint <= 0:
        return torch.zeros(B, 0, dtype=torch.long, device=xyz.device)
    if N == 0:
        raise ValueError("furthest_point_sample needs at least one point")
    if xyz.device.type == "cpu":
        sample = _fps_compiled if _compiled else _fps_numpy
        out = np.stack([sample(xyz[b].detach().float().numpy(), npoint) for b in range(B)])
        return torch.from_numpy(out)
    return _fps_torch(xyz.detach().float(), npoint)


def _fps_start(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(order, planar (3, N) float32 coordinates in that order, initial distances, position
    of point 0) for one cloud: the state both CPU loops start from."""
    order = _fps_priority_order(points.shape[0])
    p = np.ascontiguousarray(points[order].T, dtype=np.float32)  # (3, N) planar, permuted
    px, py, pz = p[0], p[1], p[2]
    mag = px * px + py * py + pz * pz
    # Skipped points never update their distance; -1 keeps them below every valid point
    # exactly like the kernel's "best = -1" start (an all-skipped cloud yields index 0).
    temp = np.where(mag.astype(np.float64) <= 1e-3, np.float32(-1.0), np.float32(1e10)).astype(np.float32)
    return order, p, temp, int(np.flatnonzero(order == 0)[0])


# Points per bucket of the compiled loop.
_FPS_BUCKET_POINTS = 64


def _fps_compiled(points: np.ndarray, npoint: int) -> np.ndarray:
    """One cloud on the CPU through compiled_loops.fps_buckets: the same samples as
    _fps_numpy, with buckets of nearby points along a Z-order curve."""
    order, p, temp, pos_of_zero = _fps_start(points)
    rows = _morton_order(p.T)
    n = rows.shape[0]
    starts = np.append(np.arange(0, n, _FPS_BUCKET_POINTS, dtype=np.int64), np.int64(n))
    q = np.ascontiguousarray(p[:, rows])
    sel = compiled_loops.fps_buckets(q[0], q[1], q[2], temp[rows], rows, starts,
                                     np.int64(pos_of_zero), npoint)
    return order[sel]


def _fps_numpy(points: np.ndarray, npoint: int) -> np.ndarray:
    """One cloud on the CPU, step by step over every point: the readable reference that
    _fps_compiled is tested against (numpy has less per-call overhead than torch here)."""
    n = points.shape[0]
    order, p, temp, pos_of_zero = _fps_start(points)
    px, py, pz = p[0], p[1], p[2]
    out = np.empty(npoint, dtype=np.int64)
    out[0] = 0
    cur = pos_of_zero
    dx = np.empty(n, np.float32)
    dy = np.empty(n, np.float32)
    dz = np.empty(n, np.float32)
    for j in range(1, npoint):
        np.subtract(px, px[cur], out=dx)
        np.subtract(py, py[cur], out=dy)
        np.subtract(pz, pz[cur], out=dz)
        np.multiply(dx, dx, out=dx)
        np.multiply(dy, dy, out=dy)
        np.multiply(dz, dz, out=dz)
        np.add(dx, dy, out=dx)
        np.add(dx, dz, out=dx)
        np.minimum(temp, dx, out=temp)
        cur = int(temp.argmax())
        out[j] = order[cur]
    return out


def _fps_torch(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """Batched device version of the same algorithm (one small kernel chain per step)."""
    B, N, _ = xyz.shape
    order = torch.from_numpy(_fps_priority_order(N)).to(xyz.device)
    p = xyz[:, order, :].permute(2, 0, 1).contiguous()  # (3, B, N)
    px, py, pz = p[0], p[1], p[2]
    mag = px * px + py * py + pz * pz
    temp = torch.where(mag.double() <= 1e-3, torch.full_like(px, -1.0), torch.full_like(px, 1e10))
    cur = torch.full((B, 1), int((order == 0).nonzero()[0, 0]), dtype=torch.long, device=xyz.device)
    sel = torch.empty(B, npoint, dtype=torch.long, device=xyz.device)
    sel[:, 0] = cur[:, 0]
    for j in range(1, npoint):
        dx = px - px.gather(1, cur)
        dy = py - py.gather(1, cur)
        dz = pz - pz.gather(1, cur)
        d = dx * dx + dy * dy + dz * dz
        temp = torch.minimum(temp, d)
        cur = temp.argmax(dim=1, keepdim=True)
        sel[:, j] = cur[:, 0]
    return order[sel]


def gather_points(xyz: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows of ``xyz`` (B, N, C) at ``idx`` (B, ...) -> (B, ..., C).

    One index_select of whole rows over the batch's flattened points: torch.gather with an
    index expanded over the channels copies the same values 8-18x slower on the CPU (the
    set-abstraction grouping of 1024 x 32 rows of 128 channels: 18.6 against 1.0 ms)."""
    B, N, C = xyz.shape
    out = xyz.reshape(B * N, C).index_select(0, batch_rows(idx, N))
    return out.reshape(*idx.shape, C)


def batch_rows(idx: torch.Tensor, n: int) -> torch.Tensor:
    """Per-cloud point indices ``idx`` (B, ...) < n as one flat index into the B * n rows of
    the batch's clouds stacked."""
    flat = idx.reshape(idx.shape[0], -1)
    if idx.shape[0] > 1:
        flat = flat + torch.arange(idx.shape[0], device=idx.device).unsqueeze(1) * n
    return flat.reshape(-1)


# --------------------------------------------------------------------------------------
# first-hit selection shared by ball and cylinder queries
# --------------------------------------------------------------------------------------
def first_hits(mask: torch.Tensor, cand: torch.Tensor | None, nsample: int) -> torch.Tensor:
    """First ``nsample`` True columns of each row in column order, kernel-padded.

    Args:
        mask: (R, K) bool hit mask; columns are in ascending point-index order.
        cand: (K,) int64 point index of each column, or None for ``arange(K)``.
        nsample: number of slots.
    Returns:
        (R, nsample) int64: hits in order, the rest filled with the first hit; 0 when
        the row has no hit (the kernel's zero-initialised output).
    """
    m = mask.detach().cpu().numpy().astype(bool)
    c = None if cand is None else cand.detach().cpu().numpy().astype(np.int64)
    R, K = m.shape
    out = np.zeros((R, 1, nsample), np.int64)
    cnt = np.zeros((R, 1), np.int64)
    rows = np.arange(R)
    _merge_hits(out, cnt, rows, 0, m, np.arange(K) if c is None else c, nsample)
    _pad(out, cnt, nsample)
    return torch.from_numpy(out[:, 0]).to(mask.device)


def _merge_hits(out: np.ndarray, cnt: np.ndarray, rows: np.ndarray, slot: int, mask: np.ndarray,
                cols: np.ndarray, nsample: int) -> None:
    """Append the hits of ``mask`` (rows x cols, cols ascending) after those already found."""
    if mask.shape[1] == 0:
        return
    cs = np.cumsum(mask, axis=1, dtype=np.int64)
    cs += cnt[rows, slot][:, None]
    sel = mask & (cs <= nsample)
    r_i, c_i = np.nonzero(sel)
    out[rows[r_i], slot, cs[r_i, c_i] - 1] = cols[c_i]
    cnt[rows, slot] = np.minimum(cs[:, -1], nsample)


def _pad(out: np.ndarray, cnt: np.ndarray, nsample: int) -> None:
    """Kernel padding: unused slots repeat slot 0 (the first hit, or the initial 0)."""
    slots = np.arange(nsample)
    empty = slots[None, None, :] >= cnt[:, :, None]
    np.copyto(out, np.broadcast_to(out[:, :, :1], out.shape), where=empty)


# Pairs per chunk of a query on an accelerator (index tensors of ~32 MB).
_DEVICE_CHUNK_PAIRS = 4_000_000


def _first_hits_device(hit_fn, M: int, N: int, nout: int, nsample: int, device) -> torch.Tensor:
    """(M, nout, nsample) first hits on the tensors' own device, dense over all N points.

    The accelerator path of the queries: on a GPU testing every (centre, point) pair is
    cheaper than copying the cloud to the host for _progressive_query. ``hit_fn(lo, hi)``
    gives the (nout, hi - lo, N) bool mask of centres lo..hi-1. Same semantics as the CPU
    path: hits in ascending point order, padded with the first, 0 when there is none.
    """
    out = torch.empty(M, nout, nsample, dtype=torch.long, device=device)  # every slot is written
    cols = torch.arange(N, device=device)
    k = min(nsample, N)
    step = max(1, _DEVICE_CHUNK_PAIRS // max(N, 1))
    for lo in range(0, M, step):
        hi = min(M, lo + step)
        mask = hit_fn(lo, hi).permute(1, 0, 2)                    # (m, nout, N)
        first = torch.where(mask, cols, N).topk(k, dim=-1, largest=False).values  # ascending
        pad = torch.where(first[..., :1] == N, 0, first[..., :1])
        first = torch.where(first == N, pad, first)
        out[lo:hi, :, :k] = first
        out[lo:hi, :, k:] = pad
    return out


def _morton_order(points: np.ndarray) -> np.ndarray:
    """Indices of (M, 3) points sorted along a Z-order curve (10 bits an axis)."""
    lo = column_min(points)
    span = np.maximum(column_max(points) - lo, 1e-9)
    q = np.clip(((points - lo) / span * 1023.0).astype(np.int64), 0, 1023)
    code = np.zeros(points.shape[0], dtype=np.int64)
    for b in range(10):
        for a in range(3):
            code |= ((q[:, a] >> b) & 1) << (3 * b + a)
    return np.argsort(code, kind="stable")


def _morton_blocks(centres: np.ndarray, per_block: int) -> list[np.ndarray]:
    """Split centre indices into spatially compact blocks along a Z-order curve."""
    m = centres.shape[0]
    if m <= per_block:
        return [np.arange(m)]
    order = _morton_order(centres)
    return [order[i : i + per_block] for i in range(0, m, per_block)]


def _grown_reach(reach: float) -> float:
    """reach [m] with the float32 rounding margin that keeps a box bound on hits safe."""
    return reach * (1.0 + 1e-4) + 1e-6


def _query_blocks(points: np.ndarray, centres: np.ndarray, reach: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre indices, ascending indices of the points any of them can hit) per block: one
    block of everything for small queries, else Morton blocks of centres, each with the
    points inside its bounding box grown by ``reach`` (a conservative bound on any hit)."""
    M, N = centres.shape[0], points.shape[0]
    if M * N <= _BRUTE_FORCE_PAIRS:
        return [(np.arange(M), np.arange(N))]
    grow = _grown_reach(reach)
    blocks = []
    for block in _morton_blocks(centres, _TILE_CENTRES):
        lo = column_min(centres[block]) - grow
        hi = column_max(centres[block]) + grow
        blocks.append((block, np.flatnonzero(rows_in_box(points, lo, hi))))
    return blocks


def _progressive_query(points: np.ndarray, centres: np.ndarray, reach: float, hit_fn, nout: int,
                       nsample: int) -> np.ndarray:
    """First-``nsample`` hits of every centre, scanning candidates in index order.

    Like the kernel, a centre stops looking once all its ``nout`` groups are full, so a
    dense cloud costs about ``nsample / hit-rate`` tests per centre, not N. Large inputs
    are split into Morton blocks of centres whose candidates are the points inside the
    block's bounding box grown by ``reach`` (a conservative bound on where any hit can
    lie); candidates stay in ascending index order, so hit order is preserved.

    ``hit_fn(rows, cols) -> (nout, len(rows), len(cols)) bool``.
    Returns (M, nout, nsample) int64.
    """
    M, N = centres.shape[0], points.shape[0]
    out = np.zeros((M, nout, nsample), np.int64)
    cnt = np.zeros((M, nout), np.int64)
    if M == 0 or N == 0:
        return out
    for rows, cand in _query_blocks(points, centres, reach):
        start, step = 0, max(512, 8 * nsample)
        while rows.size and start < cand.size:
            cols = cand[start : start + step]
            masks = hit_fn(rows, cols)
            for o in range(nout):
                _merge_hits(out, cnt, rows, o, masks[o], cols, nsample)
            rows = rows[(cnt[rows] < nsample).any(axis=1)]
            start += step
            step *= 2
    _pad(out, cnt, nsample)
    return out


# --------------------------------------------------------------------------------------
# ball query
# --------------------------------------------------------------------------------------
def ball_query(radius: float, nsample: int, xyz: torch.Tensor, new_xyz: torch.Tensor) -> torch.Tensor:
    """Indices of the first ``nsample`` points with squared distance < radius^2 (float32).

    Args:
        radius: ball radius (metres).
        nsample: neighbours per ball.
        xyz: (B, N, 3) points.
        new_xyz: (B, M, 3) ball centres.
    Returns:
        (B, M, nsample) int64 on the input's device, semantics of ``query_ball_point_kernel``.
    """
    r2 = np.float32(radius) * np.float32(radius)
    if xyz.device.type != "cpu":
        return _ball_query_device(float(r2), nsample, xyz, new_xyz)
    outs = []
    for b in range(xyz.shape[0]):
        pts = xyz[b].detach().cpu().numpy().astype(np.float32)
        ctr = new_xyz[b].detach().cpu().numpy().astype(np.float32)
        pt = np.ascontiguousarray(pts.T)
        if _compiled:
            outs.append(_ball_query_compiled(pt, ctr, radius, r2, nsample))
            continue

        def hits(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
            c = ctr[rows]
            dx = c[:, 0:1] - pt[0, cols]
            dy = c[:, 1:2] - pt[1, cols]
            dz = c[:, 2:3] - pt[2, cols]
            d2 = dx * dx + dy * dy + dz * dz
            return (d2 < r2)[None]

        outs.append(_progressive_query(pts, ctr, float(radius), hits, 1, nsample)[:, 0])
    return torch.from_numpy(np.stack(outs, 0)).to(xyz.device)


def _compiled_blocks(pt: np.ndarray, ctr: np.ndarray, reach: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rows, row_starts, cand, cand_starts) of the compiled queries: Morton blocks of
    _COMPILED_TILE_CENTRES centres, each with the points (pt, planar (3, N)) inside the
    block's bounding box grown by reach, ascending."""
    M = ctr.shape[0]
    rows = _morton_order(ctr) if M > _COMPILED_TILE_CENTRES else np.arange(M, dtype=np.int64)
    row_starts = np.append(np.arange(0, M, _COMPILED_TILE_CENTRES, dtype=np.int64), np.int64(M))
    c = ctr[rows].astype(np.float64)
    grow = _grown_reach(reach)
    lo = np.minimum.reduceat(c, row_starts[:-1], axis=0) - grow
    hi = np.maximum.reduceat(c, row_starts[:-1], axis=0) + grow
    cand, cand_starts = compiled_loops.points_in_boxes(pt, lo, hi)
    return rows, row_starts, cand, cand_starts


def _ball_query_compiled(pt: np.ndarray, ctr: np.ndarray, radius: float, r2: np.float32,
                         nsample: int) -> np.ndarray:
    """One cloud's ball query through compiled_loops.ball_first_hits -> (M, nsample)."""
    if ctr.shape[0] == 0 or pt.shape[1] == 0:
        return np.zeros((ctr.shape[0], nsample), np.int64)
    blocks = _compiled_blocks(pt, ctr, float(radius))
    return compiled_loops.ball_first_hits(pt, np.ascontiguousarray(ctr), *blocks, np.float32(r2), nsample)


def _ball_query_device(r2: float, nsample: int, xyz: torch.Tensor, new_xyz: torch.Tensor) -> torch.Tensor:
    """ball_query on the tensors' device; the same float32 operations in the same order."""
    outs = []
    for b in range(xyz.shape[0]):
        p = xyz[b].detach().float()
        c = new_xyz[b].detach().float()

        def hits(lo: int, hi: int) -> torch.Tensor:
            d = c[lo:hi, None, :] - p[None]
            dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
            return (dx * dx + dy * dy + dz * dz < r2)[None]

        outs.append(_first_hits_device(hits, c.shape[0], p.shape[0], 1, nsample, xyz.device)[:, 0])
    return torch.stack(outs, 0)


# --------------------------------------------------------------------------------------
# cylinder query
# --------------------------------------------------------------------------------------
def cylinder_query(radius: float, hmin: float, hmax_list: list[float] | tuple[float, ...] | float,
                   nsample: int, xyz: torch.Tensor, new_xyz: torch.Tensor,
                   rot: torch.Tensor) -> torch.Tensor:
    """Cylinder query of graspnet-baseline for one or several upper heights at once.

    A point p is a hit of centre c with rotation R when, with ``q = (p - c) @ R`` computed
    in the kernel's order, ``q_y^2 + q_z^2 < radius^2`` and ``hmin < q_x < hmax``.

    Args:
        radius: cylinder radius (metres).
        hmin: lower bound along the local x (approach) axis (metres).
        hmax_list: one upper bound or a list of them (metres), one query each.
        nsample: samples per cylinder.
        xyz: (B, N, 3) points.
        new_xyz: (B, M, 3) centres.
        rot: (B, M, 3, 3) rotations (columns = local axes in the cloud frame).
    Returns:
        (B, M, nsample) for a scalar ``hmax_list``, else (B, M, len(hmax_list), nsample),
        int64 on the input's device, semantics of ``query_cylinder_point_kernel``.
    """
    scalar = not isinstance(hmax_list, (list, tuple))
    hmaxs = [float(hmax_list)] if scalar else [float(h) for h in hmax_list]
    r2 = np.float32(radius) * np.float32(radius)
    hmin32 = np.float32(hmin)
    hmax32 = [np.float32(h) for h in hmaxs]
    if xyz.device.type != "cpu":
        res = _cylinder_query_device(float(r2), float(hmin32), [float(h) for h in hmax32], nsample,
                                     xyz, new_xyz, rot)
        return res[:, :, 0] if scalar else res
    reach = math.sqrt(radius**2 + max(abs(hmin), max(abs(h) for h in hmaxs)) ** 2)  # tile bound
    outs = []
    for b in range(xyz.shape[0]):
        pts = xyz[b].detach().cpu().numpy().astype(np.float32)
        ctr = new_xyz[b].detach().cpu().numpy().astype(np.float32)
        r9 = rot[b].detach().cpu().numpy().reshape(-1, 9).astype(np.float32)
        pt = np.ascontiguousarray(pts.T)
        if _compiled:
            outs.append(_cylinder_query_compiled(pt, ctr, r9, reach, r2, hmin32, hmax32, nsample))
            continue

        def hits(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
            c = ctr[rows]
            r = r9[rows]
            x = pt[0, cols] - c[:, 0:1]
            y = pt[1, cols] - c[:, 1:2]
            z = pt[2, cols] - c[:, 2:3]
            x_rot = r[:, 0:1] * x + r[:, 3:4] * y + r[:, 6:7] * z
            y_rot = r[:, 1:2] * x + r[:, 4:5] * y + r[:, 7:8] * z
            z_rot = r[:, 2:3] * x + r[:, 5:6] * y + r[:, 8:9] * z
            base = ((y_rot * y_rot + z_rot * z_rot) < r2) & (x_rot > hmin32)
            return np.stack([base & (x_rot < h) for h in hmax32])

        outs.append(_progressive_query(pts, ctr, reach, hits, len(hmaxs), nsample))
    res = torch.from_numpy(np.stack(outs, 0)).to(xyz.device)
    return res[:, :, 0] if scalar else res


def _cylinder_query_compiled(pt: np.ndarray, ctr: np.ndarray, r9: np.ndarray, reach: float,
                             r2: np.float32, hmin: np.float32, hmaxs: list[np.float32],
                             nsample: int) -> np.ndarray:
    """One cloud's cylinder query through compiled_loops.cylinder_first_hits -> (M, H, nsample)."""
    if ctr.shape[0] == 0 or pt.shape[1] == 0:
        return np.zeros((ctr.shape[0], len(hmaxs), nsample), np.int64)
    blocks = _compiled_blocks(pt, ctr, reach)
    return compiled_loops.cylinder_first_hits(pt, np.ascontiguousarray(ctr), np.ascontiguousarray(r9),
                                              *blocks, np.float32(r2), np.float32(hmin),
                                              np.array(hmaxs, np.float32), nsample)


def _cylinder_query_device(r2: float, hmin: float, hmaxs: list[float], nsample: int, xyz: torch.Tensor,
                           new_xyz: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """cylinder_query on the tensors' device -> (B, M, len(hmaxs), nsample), the CPU path's
    float32 operations in the same order."""
    outs = []
    for b in range(xyz.shape[0]):
        p = xyz[b].detach().float()
        c = new_xyz[b].detach().float()
        r = rot[b].detach().float().reshape(-1, 9)

        def hits(lo: int, hi: int) -> torch.Tensor:
            x = p[None, :, 0] - c[lo:hi, 0:1]
            y = p[None, :, 1] - c[lo:hi, 1:2]
            z = p[None, :, 2] - c[lo:hi, 2:3]
            rr = r[lo:hi]
            x_rot = rr[:, 0:1] * x + rr[:, 3:4] * y + rr[:, 6:7] * z
            y_rot = rr[:, 1:2] * x + rr[:, 4:5] * y + rr[:, 7:8] * z
            z_rot = rr[:, 2:3] * x + rr[:, 5:6] * y + rr[:, 8:9] * z
            base = ((y_rot * y_rot + z_rot * z_rot) < r2) & (x_rot > hmin)
            return torch.stack([base & (x_rot < h) for h in hmaxs])

        outs.append(_first_hits_device(hits, c.shape[0], p.shape[0], len(hmaxs), nsample, xyz.device))
    return torch.stack(outs, 0)


# --------------------------------------------------------------------------------------
# grouping and interpolation
# --------------------------------------------------------------------------------------
def group_points(features: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Channel-first grouping of the extension: (B, C, N) at (B, M, S) -> (B, C, M, S)."""
    B, C, _ = features.shape
    _, M, S = idx.shape
    flat = idx.reshape(B, 1, M * S).expand(-1, C, -1)
    return torch.gather(features, 2, flat).reshape(B, C, M, S)


def three_nn(unknown: torch.Tensor, known: torch.Tensor, chunk: int = 2048) -> tuple[torch.Tensor, torch.Tensor]:
    """Three nearest ``known`` points of each ``unknown`` point.

    Args:
        unknown: (B, n, 3) query points.
        known: (B, m, 3) reference points.
    Returns:
        dist (B, n, 3) Euclidean distance (sqrt of the float32 squared distance) and
        idx (B, n, 3) int64, ascending, ties to the lower index (the kernel's strict ``<``).
        With fewer than 3 known points the missing slots get index 0 and distance inf.
    """
    B, n, _ = unknown.shape
    m = known.shape[1]
    dist2 = torch.full((B, n, 3), float("inf"), dtype=torch.float32, device=unknown.device)
    idx = torch.zeros(B, n, 3, dtype=torch.long, device=unknown.device)
    for b in range(B):
        kx, ky, kz = known[b, :, 0].float(), known[b, :, 1].float(), known[b, :, 2].float()
        for s in range(0, n, chunk):
            u = unknown[b, s : s + chunk].float()
            dx = u[:, 0:1] - kx
            dy = u[:, 1:2] - ky
            dz = u[:, 2:3] - kz
            d = dx * dx + dy * dy + dz * dz
            for j in range(min(3, m)):
                # argmin returns the first minimum: the kernel's ties-to-lower-index.
                v, i = d.min(dim=1)
                dist2[b, s : s + chunk, j] = v
                idx[b, s : s + chunk, j] = i
                d.scatter_(1, i.unsqueeze(1), float("inf"))
    return torch.sqrt(dist2), idx


def three_interpolate(features: torch.Tensor, idx: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weighted sum of three features: (B, C, m) at (B, n, 3) with (B, n, 3) -> (B, C, n)."""
    B, C, _ = features.shape
    n = idx.shape[1]
    out = None
    for j in range(3):
        g = torch.gather(features, 2, idx[:, :, j].reshape(B, 1, n).expand(-1, C, -1))
        term = weight[:, :, j].unsqueeze(1) * g
        out = term if out is None else out + term
    return out
