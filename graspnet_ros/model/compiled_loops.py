"""numba-compiled CPU loops of point_ops: steps that numpy can only run as long chains of small calls.

Farthest point sampling picks one point per step, and each step depends on the last, so
numpy spends it in nine calls over the whole cloud (about 37 us a step on 20 000 points
here). The loop below runs the same float32 arithmetic but visits only the buckets of
points that the new sample can bring closer: a bucket whose bounding box lies farther from
the sample than the bucket's largest current distance keeps every distance unchanged.
Late steps then touch a few buckets instead of the cloud. Written by hand because the
libraries that sample this way (fpsample, open3d) neither skip the points the CUDA kernel
skips nor break ties the way it does, and the detector's grasps must stay the same.
"""

from __future__ import annotations

import numba
import numpy as np

# Relative and absolute margins on a bucket's distance bound: the float32 distance of a
# point may come out up to about 5 roundings (3e-7 relative) below the exact one.
_BOUND_REL = 1e-6
_BOUND_ABS = 1e-30


@numba.njit(cache=True, nogil=True)
def _bucket_max(temp: np.ndarray, pos: np.ndarray, s: int, e: int) -> tuple[np.float32, np.int64]:
    """Largest distance of one bucket and its position, ties to the lowest position
    (numpy's first-argmax over the positions)."""
    best = temp[s]
    arg = pos[s]
    for i in range(s + 1, e):
        v = temp[i]
        if v > best or (v == best and pos[i] < arg):
            best = v
            arg = pos[i]
    return best, arg


@numba.njit(cache=True, nogil=True)
def fps_buckets(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, temp: np.ndarray, pos: np.ndarray,
                starts: np.ndarray, start_pos: np.int64, npoint: int) -> np.ndarray:
    """Farthest point sampling over points stored bucket by bucket.

    Args:
        qx, qy, qz: (N,) float32 coordinates, bucket by bucket.
        temp: (N,) float32 initial distances in the same order (-1 for points never picked);
            updated in place.
        pos: (N,) int64 position of each point in the tie-break order: among equal
            distances the lowest position is picked.
        starts: (K + 1,) int64 bucket boundaries: bucket k holds rows starts[k]..starts[k+1]-1.
        start_pos: position of the first sample.
        npoint: samples to pick.
    Returns:
        (npoint,) int64 positions of the samples, in the order picked.
    """
    nb = starts.shape[0] - 1
    lo = np.empty((nb, 3), np.float64)
    hi = np.empty((nb, 3), np.float64)
    bmax = np.empty(nb, np.float32)
    barg = np.empty(nb, np.int64)
    row_of = np.empty(qx.shape[0], np.int64)
    for k in range(nb):
        s, e = starts[k], starts[k + 1]
        lo[k, 0] = hi[k, 0] = qx[s]
        lo[k, 1] = hi[k, 1] = qy[s]
        lo[k, 2] = hi[k, 2] = qz[s]
        for i in range(s, e):
            row_of[pos[i]] = i
            lo[k, 0] = min(lo[k, 0], qx[i])
            hi[k, 0] = max(hi[k, 0], qx[i])
            lo[k, 1] = min(lo[k, 1], qy[i])
            hi[k, 1] = max(hi[k, 1], qy[i])
            lo[k, 2] = min(lo[k, 2], qz[i])
            hi[k, 2] = max(hi[k, 2], qz[i])
        bmax[k], barg[k] = _bucket_max(temp, pos, s, e)
    out = np.empty(npoint, np.int64)
    out[0] = start_pos
    cur = row_of[start_pos]
    for j in range(1, npoint):
        cx, cy, cz = qx[cur], qy[cur], qz[cur]
        best = np.float32(-np.inf)
        best_pos = np.int64(qx.shape[0])
        for k in range(nb):
            m = bmax[k]
            if m > 0.0:
                gx = max(lo[k, 0] - cx, 0.0, cx - hi[k, 0])
                gy = max(lo[k, 1] - cy, 0.0, cy - hi[k, 1])
                gz = max(lo[k, 2] - cz, 0.0, cz - hi[k, 2])
                bound = (gx * gx + gy * gy + gz * gz) * (1.0 - _BOUND_REL) - _BOUND_ABS
                if bound <= m:
                    s, e = starts[k], starts[k + 1]
                    for i in range(s, e):
                        dx = qx[i] - cx
                        dy = qy[i] - cy
                        dz = qz[i] - cz
                        d = dx * dx + dy * dy + dz * dz
                        if d < temp[i]:
                            temp[i] = d
                    bmax[k], barg[k] = _bucket_max(temp, pos, s, e)
            if bmax[k] > best or (bmax[k] == best and barg[k] < best_pos):
                best = bmax[k]
                best_pos = barg[k]
        out[j] = best_pos
        cur = row_of[best_pos]
    return out


@numba.njit(cache=True, nogil=True)
def ball_first_hits(pts: np.ndarray, ctr: np.ndarray, rows: np.ndarray, row_starts: np.ndarray,
                    cand: np.ndarray, cand_starts: np.ndarray, r2: np.float32,
                    nsample: int) -> np.ndarray:
    """First nsample points with float32 squared distance < r2 of each centre, in point order.

    Args:
        pts: (3, N) float32 planar points; ctr: (M, 3) float32 centres.
        rows, row_starts: centre indices by block: block k holds rows[row_starts[k]:row_starts[k+1]].
        cand, cand_starts: candidate point indices by block, ascending within a block (every
            point a centre of the block can hit).
        r2: squared radius; nsample: slots per centre.
    Returns:
        (M, nsample) int64: hits in point order, the rest filled with the first hit, 0 for
        a centre with none (the CUDA kernel's padding).
    """
    out = np.zeros((ctr.shape[0], nsample), np.int64)
    for k in range(row_starts.shape[0] - 1):
        c0, c1 = cand_starts[k], cand_starts[k + 1]
        for r in range(row_starts[k], row_starts[k + 1]):
            j = rows[r]
            cx, cy, cz = ctr[j, 0], ctr[j, 1], ctr[j, 2]
            cnt = 0
            for t in range(c0, c1):
                i = cand[t]
                dx = cx - pts[0, i]
                dy = cy - pts[1, i]
                dz = cz - pts[2, i]
                if dx * dx + dy * dy + dz * dz < r2:
                    out[j, cnt] = i
                    cnt += 1
                    if cnt == nsample:
                        break
            for s in range(cnt, nsample):
                out[j, s] = out[j, 0]
    return out


@numba.njit(cache=True, nogil=True)
def _mark_in_box(px: np.ndarray, py: np.ndarray, pz: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 mark: np.ndarray) -> int:
    """mark[i] = point i lies in the box lo..hi (inclusive); returns how many do."""
    x0, y0, z0, x1, y1, z1 = lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    count = 0
    for i in range(px.shape[0]):
        m = (px[i] >= x0) & (px[i] <= x1) & (py[i] >= y0) & (py[i] <= y1) & (pz[i] >= z0) & (pz[i] <= z1)
        mark[i] = m
        count += m
    return count


@numba.njit(cache=True, nogil=True)
def points_in_boxes(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the points inside each box, ascending, box after box.

    Args:
        pts: (3, N) float32 planar points; lo, hi: (K, 3) float64 box corners (inclusive).
    Returns:
        (indices, starts): box k's points are indices[starts[k]:starts[k+1]].
    """
    n, nb = pts.shape[1], lo.shape[0]
    px, py, pz = pts[0], pts[1], pts[2]
    mark = np.empty(n, np.bool_)
    starts = np.zeros(nb + 1, np.int64)
    chunks = []
    for k in range(nb):
        count = _mark_in_box(px, py, pz, lo[k], hi[k], mark)
        chunks.append(np.flatnonzero(mark))
        starts[k + 1] = starts[k] + count
    inside = np.empty(starts[nb], np.int64)
    for k in range(nb):
        inside[starts[k]:starts[k + 1]] = chunks[k]
    return inside, starts


@numba.njit(cache=True, nogil=True)
def cylinder_first_hits(pts: np.ndarray, ctr: np.ndarray, rot9: np.ndarray, rows: np.ndarray,
                        row_starts: np.ndarray, cand: np.ndarray, cand_starts: np.ndarray,
                        r2: np.float32, hmin: np.float32, hmaxs: np.ndarray, nsample: int) -> np.ndarray:
    """First nsample points of each centre's cylinders, one per upper height, in point order.

    A point p is in centre c's cylinder of height h when q = (p - c) @ R, computed in float32
    as ((R0 x + R3 y) + R6 z) and so on, has q_y^2 + q_z^2 < r2 and hmin < q_x < h.

    Args:
        pts: (3, N) float32 planar points; ctr: (M, 3) float32 centres; rot9: (M, 9) float32
            rotations, row-major; rows, row_starts, cand, cand_starts: as ball_first_hits.
        r2, hmin: squared radius and lower height; hmaxs: (H,) float32 upper heights.
    Returns:
        (M, H, nsample) int64, padded as ball_first_hits.
    """
    nout = hmaxs.shape[0]
    out = np.zeros((ctr.shape[0], nout, nsample), np.int64)
    cnt = np.empty(nout, np.int64)
    for k in range(row_starts.shape[0] - 1):
        c0, c1 = cand_starts[k], cand_starts[k + 1]
        for r in range(row_starts[k], row_starts[k + 1]):
            j = rows[r]
            cx, cy, cz = ctr[j, 0], ctr[j, 1], ctr[j, 2]
            m = rot9[j]
            cnt[:] = 0
            full = 0
            for t in range(c0, c1):
                i = cand[t]
                x = pts[0, i] - cx
                y = pts[1, i] - cy
                z = pts[2, i] - cz
                x_rot = m[0] * x + m[3] * y + m[6] * z
                y_rot = m[1] * x + m[4] * y + m[7] * z
                z_rot = m[2] * x + m[5] * y + m[8] * z
                if y_rot * y_rot + z_rot * z_rot < r2 and x_rot > hmin:
                    for o in range(nout):
                        if cnt[o] < nsample and x_rot < hmaxs[o]:
                            out[j, o, cnt[o]] = i
                            cnt[o] += 1
                            full += cnt[o] == nsample
                    if full == nout:
                        break
            for o in range(nout):
                for s in range(cnt[o], nsample):
                    out[j, o, s] = out[j, o, 0]
    return out
