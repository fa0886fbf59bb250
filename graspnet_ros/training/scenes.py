"""Seeded random table scenes: complete geometry for labels + eye-in-hand camera views.

(Surface samplers first; the pybullet scene generator follows.)
"""

from __future__ import annotations

import numpy as np


# ----------------------------------------------------------------------------- surfaces

def _grid(lo: float, hi: float, spacing: float) -> np.ndarray:
    n = max(1, int(np.ceil((hi - lo) / spacing)))
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


def sample_box_surface(size, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on a box centred at the origin (edges `size`), on a
    regular grid of about `spacing` on each face (cell centres: no edge duplicates)."""
    size = np.asarray(size, dtype=np.float64)
    h = size / 2
    pts, nrm = [], []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        ga, gb = np.meshgrid(_grid(-h[a], h[a], spacing), _grid(-h[b], h[b], spacing), indexing="ij")
        for sgn in (-1.0, 1.0):
            p = np.zeros((ga.size, 3))
            p[:, a], p[:, b], p[:, axis] = ga.ravel(), gb.ravel(), sgn * h[axis]
            n = np.zeros_like(p)
            n[:, axis] = sgn
            pts.append(p)
            nrm.append(n)
    return np.concatenate(pts), np.concatenate(nrm)


def sample_cylinder_surface(diameter: float, height: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on a z-axis cylinder centred at the origin."""
    r, hz = diameter / 2, height / 2
    na = max(8, int(np.ceil(2 * np.pi * r / spacing)))
    ang = (np.arange(na) + 0.5) * 2 * np.pi / na
    zs = _grid(-hz, hz, spacing)
    A, Zs = np.meshgrid(ang, zs, indexing="ij")
    side = np.stack([r * np.cos(A.ravel()), r * np.sin(A.ravel()), Zs.ravel()], axis=1)
    side_n = np.stack([np.cos(A.ravel()), np.sin(A.ravel()), np.zeros(A.size)], axis=1)
    g = _grid(-r, r, spacing)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    inside = gx ** 2 + gy ** 2 <= r ** 2
    cap = np.stack([gx[inside], gy[inside]], axis=1)
    pts, nrm = [side], [side_n]
    for sgn in (-1.0, 1.0):
        pts.append(np.c_[cap, np.full(len(cap), sgn * hz)])
        nrm.append(np.tile([0.0, 0.0, sgn], (len(cap), 1)))
    return np.concatenate(pts), np.concatenate(nrm)


def sample_mesh_surface(vertices: np.ndarray, faces: np.ndarray, spacing: float,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random points on a triangle mesh, about one per spacing^2 of area,
    with face normals oriented outwards (the mesh's winding is flipped if its signed
    volume is negative)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(b - a, c - a)
    area2 = np.linalg.norm(cr, axis=1)
    keep = area2 > 1e-14
    a, b, c, cr, area2 = a[keep], b[keep], c[keep], cr[keep], area2[keep]
    normals = cr / area2[:, None]
    centre = v.mean(axis=0)
    signed_volume = np.sum(np.einsum("ij,ij->i", a - centre, cr)) / 6.0
    if signed_volume < 0:
        normals = -normals
    total = area2.sum() / 2
    n = max(16, int(np.ceil(total / spacing ** 2)))
    tri = rng.choice(len(a), size=n, p=area2 / area2.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    pts = (1 - s)[:, None] * a[tri] + (s * (1 - r2))[:, None] * b[tri] + (s * r2)[:, None] * c[tri]
    return pts, normals[tri]


def transform(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    return np.asarray(points) @ T[:3, :3].T + T[:3, 3]
