"""Synthetic snapshot clouds for planning tests and benchmarks: a table with three objects."""

import numpy as np

TABLE_Z = 0.20


def table(x=(0.25, 0.75), y=(-0.30, 0.30), step=0.008) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(*x, step), np.arange(*y, step), indexing="ij")
    return np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, TABLE_Z)]


def box(center_xy, size, rot_z=0.0, step=0.002, side_step=0.004) -> np.ndarray:
    """Top face densely, the four sides sparsely, as a camera above the table sees a box."""
    sx, sy, sz = size
    u, v = np.meshgrid(np.arange(-sx / 2, sx / 2 + 1e-9, step),
                       np.arange(-sy / 2, sy / 2 + 1e-9, step), indexing="ij")
    top = np.c_[u.ravel(), v.ravel(), np.full(u.size, sz)]
    zs = np.arange(0.0, sz, side_step)
    sides = []
    for s in np.arange(-sx / 2, sx / 2 + 1e-9, side_step):
        sides += [np.c_[np.full(zs.size, s), np.full(zs.size, -sy / 2), zs],
                  np.c_[np.full(zs.size, s), np.full(zs.size, sy / 2), zs]]
    for s in np.arange(-sy / 2, sy / 2 + 1e-9, side_step):
        sides += [np.c_[np.full(zs.size, -sx / 2), np.full(zs.size, s), zs],
                  np.c_[np.full(zs.size, sx / 2), np.full(zs.size, s), zs]]
    local = np.vstack([top] + sides)
    c, s_ = np.cos(rot_z), np.sin(rot_z)
    Rz = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    return local @ Rz.T + np.array([center_xy[0], center_xy[1], TABLE_Z])


def cylinder(center_xy, diameter, height, step=0.002, side_step=0.004) -> np.ndarray:
    r = diameter / 2
    u, v = np.meshgrid(np.arange(-r, r + 1e-9, step), np.arange(-r, r + 1e-9, step), indexing="ij")
    keep = u**2 + v**2 <= r**2
    top = np.c_[u[keep], v[keep], np.full(keep.sum(), height)]
    ang = np.arange(0, 2 * np.pi, side_step / r)
    zs = np.arange(0.0, height, side_step)
    A, Z = np.meshgrid(ang, zs, indexing="ij")
    side = np.c_[r * np.cos(A.ravel()), r * np.sin(A.ravel()), Z.ravel()]
    return np.vstack([top, side]) + np.array([center_xy[0], center_xy[1], TABLE_Z])


def remove_under(points: np.ndarray, center_xy, half: float) -> np.ndarray:
    """Drops the table points an object hides from the camera above it."""
    d = np.abs(points[:, :2] - np.asarray(center_xy))
    return points[~((d[:, 0] < half) & (d[:, 1] < half) & (points[:, 2] <= TABLE_Z + 1e-6))]


# The pick-and-place scene (worlds/pick_place.yaml): 40 mm cube, Ø60 mm cylinder, 50 mm cube on the table.
CUBE40 = dict(center=(0.50, -0.13), size=(0.04, 0.04, 0.04))
CYL60 = dict(center=(0.50, 0.0), diameter=0.06, height=0.06)
CUBE50 = dict(center=(0.50, 0.13), size=(0.05, 0.05, 0.05))


def seed_scene() -> np.ndarray:
    tab = table()
    for c, half in ((CUBE40["center"], 0.02), (CYL60["center"], 0.03), (CUBE50["center"], 0.025)):
        tab = remove_under(tab, c, half)
    return np.vstack([
        tab,
        box(CUBE40["center"], CUBE40["size"]),
        cylinder(CYL60["center"], CYL60["diameter"], CYL60["height"]),
        box(CUBE50["center"], CUBE50["size"]),
    ])


def top_grasp_R(closing_world=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Grasp rotation for a top-down grasp: approach -z, closing along `closing_world`."""
    a = np.array([0.0, 0.0, -1.0])
    c = np.asarray(closing_world, float)
    c = c - a * (c @ a)
    c /= np.linalg.norm(c)
    return np.column_stack([a, c, np.cross(a, c)])


def wall_scene() -> tuple[np.ndarray, dict, dict]:
    """A 25 cm wall across the table between a start on one side and a cube on the other:
    the free motion must go over it (RRTConnect has to work, a straight line does not)."""
    wall = box((0.45, 0.0), (0.30, 0.02, 0.25), step=0.005, side_step=0.005)
    cube = dict(center=(0.45, 0.18), size=(0.04, 0.04, 0.04))
    tab = remove_under(table(), cube["center"], 0.02)
    start_hand = dict(position=(0.45, -0.18, 0.33))
    return np.vstack([tab, wall, box(cube["center"], cube["size"])]), cube, start_hand
