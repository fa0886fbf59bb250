"""GraspNet-style grasp labels from complete scene geometry (vectorised numpy).

For every grasp point g (a surface point of an object) and every grasp of the template
grid -- 300 views x 12 in-plane angles x 4 depths, the network's own templates -- this
computes, in the frame the geometry is given in (world: the table is the plane z = table_z):

- quality: the lowest friction coefficient level mu in MU_LEVELS for which the two finger
  contacts are antipodal (the contact line lies inside both friction cones); 0 = none.
  Contacts: the parallel pads close along the closing axis y on the object's points inside
  the finger slab (x in [d - finger_length, d], |z| < finger_height/2); each pad touches the
  patch of points within `contact_eps` of the extreme y. The contact normal of a patch is
  its point best aligned with the pad normal, the contact line joins the two patch centroids;
  mu_min = tan(largest angle between a contact normal and the contact line).
- width: the contact-to-contact distance along y [m] (the physical opening needed). It must
  lie in [min_width, gripper.max_grasp_width] (0.08 m minus clearance).
- collision: the open Panda fingers, the hand housing plus approach corridor (gripper.py)
  against the table (exact, analytic) and against every object's surface points (the grasped
  object included); other objects inside the closing space count too.
- tolerance: graspnet-baseline's definition (generate_tolerance_label.py) on the final,
  collision-aware labels: the largest radius r in TOLERANCE_RADII such that >= 80 % of the
  same object's grasp points within r have a good (mu <= TOLERANCE_MU), collision-free grasp
  with the same (view, angle, depth). Collision-free grasps only; others get 0.

Label layout (per scene, world frame): `level` (Np, V, A, D) uint8, 0 = no grasp (bad
quality or collision), k = MU_LEVELS[k-1]; `width` the same shape, float32 [m], the physical
contact distance; `tolerance` float32 [m]. Network targets (loss.py) follow graspnet-baseline:
score = log(MU_MAX / mu) (0 for none), width target = width / WIDTH_DECODE_SCALE (decode
multiplies by 1.2, so the decoded width is the physical opening), tolerance as is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from graspnet_ros.gripper import PANDA_GRIPPER, GripperModel
from ros_common.voxels import voxel_first_indices

NUM_VIEW = 300
NUM_ANGLE = 12
DEPTHS = (0.01, 0.02, 0.03, 0.04)
NUM_DEPTH = len(DEPTHS)
MU_LEVELS = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)  # GraspNet's friction levels
MU_MAX = MU_LEVELS[-1]
WIDTH_DECODE_SCALE = 1.2  # pred_decode multiplies the width head by this (dataset habit)
TOLERANCE_RADII = tuple(0.005 * i for i in range(11))  # 0 .. 0.05 m
TOLERANCE_MU = 0.6        # graspnet-baseline uses 0.55 on its 0.1-step levels
TOLERANCE_POS_RATIO = 0.8


# ----------------------------------------------------------------------------- templates

def grasp_views(num_view: int = NUM_VIEW) -> np.ndarray:
    """(V, 3) Fibonacci-lattice view vectors, float64 (design notes in docs/, "The network")."""
    phi = (np.sqrt(5) - 1) / 2
    i = np.arange(num_view, dtype=np.float64)
    z = (2 * i + 1) / num_view - 1
    x = np.sqrt(1 - z ** 2) * np.cos(2 * i * np.pi * phi)
    y = np.sqrt(1 - z ** 2) * np.sin(2 * i * np.pi * phi)
    return np.stack([x, y, z], axis=1)


def viewpoint_to_matrix(towards: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations from approach vectors (K, 3) and in-plane angles (K,) [rad]:
    columns [approach, closing, thickness], R = [x y z] @ Rx(angle) (graspnet-baseline)."""
    towards = np.asarray(towards, dtype=np.float64).reshape(-1, 3)
    angle = np.broadcast_to(np.asarray(angle, dtype=np.float64), towards.shape[:1])
    ax = towards / np.linalg.norm(towards, axis=1, keepdims=True)
    ay = np.stack([-towards[:, 1], towards[:, 0], np.zeros(len(towards))], axis=1)
    zero = np.linalg.norm(ay, axis=1) == 0
    ay[zero] = [0.0, 1.0, 0.0]
    ay /= np.linalg.norm(ay, axis=1, keepdims=True)
    az = np.cross(ax, ay)
    R0 = np.stack([ax, ay, az], axis=2)
    c, s = np.cos(angle), np.sin(angle)
    Rx = np.zeros((len(angle), 3, 3))
    Rx[:, 0, 0] = 1
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c, -s, s, c
    return R0 @ Rx


def template_rotations(num_view: int = NUM_VIEW, num_angle: int = NUM_ANGLE) -> np.ndarray:
    """(V, A, 3, 3) grasp rotations of the template grid: approach = -view, angle k*pi/A."""
    v = grasp_views(num_view)
    ang = np.arange(num_angle) * np.pi / num_angle
    R = viewpoint_to_matrix(np.repeat(-v, num_angle, axis=0), np.tile(ang, num_view))
    return R.reshape(num_view, num_angle, 3, 3)


def score_from_level(level: np.ndarray) -> np.ndarray:
    """Network score target log(MU_MAX / mu) from label levels (0 -> 0)."""
    lut = np.concatenate([[0.0], np.log(MU_MAX / np.asarray(MU_LEVELS))]).astype(np.float32)
    return lut[np.asarray(level)]


# ----------------------------------------------------------------------------- geometry

@dataclass
class SceneGeometry:
    """Complete scene geometry for labelling: object surface samples in one frame whose z
    axis is up, with the table top the plane z = table_z (objects never below it)."""

    points: np.ndarray   # (M, 3) float, surface samples of all objects
    normals: np.ndarray  # (M, 3) outward unit normals
    obj: np.ndarray      # (M,) int object index >= 0
    table_z: float
    coarse_spacing: float = 0.008  # resolution of the points tested against the hand

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float64)
        self.normals = np.asarray(self.normals, dtype=np.float64)
        self.obj = np.asarray(self.obj, dtype=np.int64)
        self.tree = cKDTree(self.points)
        keep = voxel_first_indices(self.points, self.coarse_spacing)
        self.coarse_points = self.points[keep]
        self.coarse_obj = self.obj[keep]
        self.coarse_tree = cKDTree(self.coarse_points)


@dataclass
class LabelConfig:
    num_view: int = NUM_VIEW
    num_angle: int = NUM_ANGLE
    depths: tuple[float, ...] = DEPTHS
    mu_levels: tuple[float, ...] = MU_LEVELS
    contact_eps: float = 0.002   # patch thickness behind the extreme point [m]
    min_width: float = 0.002     # thinner slabs are not gripped reliably [m]
    table_margin: float = 0.001  # the gripper must stay this far above the table [m]
    # views whose approach points out of the surface at the grasp point (approach . normal >
    # -inward_view_cos ... i.e. the hand would come from inside the object) are skipped
    # (labelled 0) when grasp normals are given; None keeps all views.
    inward_view_cos: float | None = -0.3
    gripper: GripperModel = field(default_factory=lambda: PANDA_GRIPPER)


@dataclass
class GraspLabels:
    """Labels of one scene (see module docstring). Arrays are (Np, V, A, D) unless noted."""

    points: np.ndarray     # (Np, 3) grasp points
    obj: np.ndarray        # (Np,) object index
    quality: np.ndarray    # uint8 level ignoring collisions (0 = none)
    collision: np.ndarray  # bool
    width: np.ndarray      # float32 [m], physical contact distance (valid where quality > 0)
    tolerance: np.ndarray = None  # float32 [m]

    @property
    def level(self) -> np.ndarray:
        """Final label level: quality with collisions removed."""
        return np.where(self.collision, 0, self.quality).astype(np.uint8)


class GraspLabeler:
    """Labels grasp points of a SceneGeometry on the template grid of LabelConfig."""

    def __init__(self, cfg: LabelConfig | None = None, rotations: np.ndarray | None = None):
        """rotations: (V, 3, 3) grasp rotations to label in place of the template grid, each
        at in-plane angle 0 only (pose_judge.py judges given poses this way)."""
        self.cfg = cfg or LabelConfig()
        c = self.cfg
        if rotations is None:
            self.R = template_rotations(c.num_view, c.num_angle)       # (V, A, 3, 3)
        else:
            self.R = np.asarray(rotations, dtype=np.float64).reshape(-1, 1, 3, 3)
        self.num_view, self.num_angle = self.R.shape[:2]
        self.approach = self.R[:, 0, :, 0]                               # (V, 3)
        self.y0 = self.R[:, 0, :, 1]                                     # (V, 3) closing at angle 0
        self.z0 = self.R[:, 0, :, 2]
        ang = np.arange(self.num_angle) * np.pi / self.num_angle
        self.cos = np.cos(ang)[None, :, None]                            # (1, A, 1)
        self.sin = np.sin(ang)[None, :, None]
        self.closing = self.R[:, :, :, 1]                                # (V, A, 3)
        g = c.gripper
        self.near_radius = float(np.sqrt((g.finger_length) ** 2 + (g.max_width / 2 + g.root_setback
                                 + max(g.root_thickness, g.pad_thickness)) ** 2 + (g.finger_height / 2) ** 2)) + 0.005
        self.far_radius = g.reach(max(c.depths)) + 0.005
        # lowest point of the gripper relative to the grasp point, per template and depth:
        # z of R @ corner; only the third row of R matters.
        zrow = self.R[:, :, 2, :]                                        # (V, A, 3)
        low = []
        for d in c.depths:
            corners = g.box_corners(d)                                   # (K, 3)
            low.append((zrow @ corners.T).min(axis=2))                  # (V, A)
        self.lowest = np.stack(low, axis=2)                              # (V, A, D)
        self.mu_levels = np.asarray(c.mu_levels)
        d = np.asarray(c.depths)
        self.near_bounds = np.unique(np.concatenate([d, d - g.pad_length, d - g.finger_length]))
        hx1 = -g.hand_front
        self.far_bounds = np.unique(np.concatenate([d + hx1, d + hx1 - g.hand_length - g.approach_dist]))

    # ------------------------------------------------------------------ per scene
    def label(self, geom: SceneGeometry, grasp_points: np.ndarray, grasp_obj: np.ndarray,
              grasp_normals: np.ndarray | None = None, with_tolerance: bool = True,
              progress=None) -> GraspLabels:
        c = self.cfg
        P = np.asarray(grasp_points, dtype=np.float64).reshape(-1, 3)
        O = np.asarray(grasp_obj, dtype=np.int64).reshape(-1)
        V, A, D = self.num_view, self.num_angle, len(c.depths)
        quality = np.zeros((len(P), V, A, D), np.uint8)
        collision = np.ones((len(P), V, A, D), bool)
        width = np.zeros((len(P), V, A, D), np.float32)
        near_lists = geom.tree.query_ball_point(P, self.near_radius)
        far_lists = geom.coarse_tree.query_ball_point(P, self.far_radius)
        for i in range(len(P)):
            n_g = None if grasp_normals is None else np.asarray(grasp_normals[i], dtype=np.float64)
            q, col, w = self.label_point(geom, P[i], n_g, O[i], np.asarray(near_lists[i], dtype=np.int64),
                                         np.asarray(far_lists[i], dtype=np.int64))
            quality[i], collision[i], width[i] = q, col, w
            if progress is not None:
                progress(1)
        labels = GraspLabels(P.astype(np.float32), O, quality, collision, width)
        if with_tolerance:
            labels.tolerance = self.tolerance(labels)
        return labels

    def label_point(self, geom: SceneGeometry, g: np.ndarray, n_g: np.ndarray | None, obj: int,
                    near: np.ndarray, far: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """quality (V,A,D) uint8, collision (V,A,D) bool, width (V,A,D) float32 of one point.

        Work is done on (view, point) pairs that can matter at all: a point takes part in a
        view only when it lies in the cylinder swept by the fingers (or the hand) around the
        approach axis. Pairs are sorted by (view, x-segment), where the x-segments are cut
        at every box face of every depth, so every per-depth quantity is a max/any over a
        run of segments: one `reduceat` per quantity for all views, angles and depths.
        """
        c, gr = self.cfg, self.cfg.gripper
        V, A, D = self.num_view, self.num_angle, len(c.depths)
        depths = np.asarray(c.depths)
        quality = np.zeros((V, A, D), np.uint8)
        collision = np.ones((V, A, D), bool)
        width = np.zeros((V, A, D), np.float32)

        # table: exact for the boxes of the gripper model
        table_free = g[2] + self.lowest > geom.table_z + c.table_margin  # (V, A, D)
        keep_v = table_free.any(axis=(1, 2))
        if n_g is not None and c.inward_view_cos is not None:
            # the approach must not point out of the surface (the hand would come from inside)
            keep_v &= (-self.approach) @ n_g >= c.inward_view_cos
        vs = np.flatnonzero(keep_v)
        if len(vs) == 0 or len(near) == 0:
            return quality, collision, width
        Vs = len(vs)
        h2 = np.float32(gr.finger_height / 2)
        w2 = np.float32(gr.max_width / 2)
        cos = self.cos[0, :, 0].astype(np.float32)[:, None]             # (A, 1)
        sin = self.sin[0, :, 0].astype(np.float32)[:, None]
        ax, y0, z0 = (m.astype(np.float32) for m in (self.approach[vs], self.y0[vs], self.z0[vs]))

        # ---------------- near points: contacts (own object), fingers, closing space
        own_pt = geom.obj[near] == obj
        rel = (geom.points[near] - g).astype(np.float32)
        X, U, W = ax @ rel.T, y0 @ rel.T, z0 @ rel.T                    # (Vs, Mn)
        lat_r = np.float32(w2 + gr.root_setback + gr.root_thickness)
        x_lo = np.float32(min(depths) - gr.finger_length)
        rel_mask = (X <= depths.max()) & (X >= x_lo) & (U * U + W * W <= lat_r * lat_r + h2 * h2)
        vi, mi = np.nonzero(rel_mask)
        if len(vi):
            bnd = self.near_bounds
            seg = np.searchsorted(bnd, X[vi, mi]).astype(np.int16)      # 0..S-1
            S = len(bnd) + 1
            key = vi.astype(np.int16) * S + seg
            order = np.argsort(key, kind="stable")
            vi, mi, key = vi[order], mi[order], key[order]
            counts = np.bincount(key, minlength=Vs * S)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            nonempty = counts > 0
            idx = np.minimum(starts, len(key) - 1)
            Uk, Wk = U[vi, mi], W[vi, mi]
            Y = cos * Uk + sin * Wk                                      # (A, K)
            Z = cos * Wk - sin * Uk
            band = np.abs(Z) < h2
            absY = np.abs(Y)
            own = own_pt[mi]

            def seg_any(mask):
                r = np.logical_or.reduceat(mask, idx, axis=1) & nonempty
                return r.reshape(A, Vs, S)

            def seg_max(vals):
                r = np.maximum.reduceat(vals, idx, axis=1)
                r[:, ~nonempty] = 0
                return r.reshape(A, Vs, S)

            pad = seg_any(band & (absY >= w2) & (absY <= w2 + gr.pad_thickness))
            root = seg_any(band & (absY >= w2 + gr.root_setback) & (absY <= lat_r))
            close = seg_any(band & (absY < w2) & ~own)
            col = np.zeros((A, Vs, D), bool)
            for j, d in enumerate(depths):
                sp = self._segs(bnd, d - gr.pad_length, d)
                sr = self._segs(bnd, d - gr.finger_length, d - gr.pad_length)
                sf = self._segs(bnd, d - gr.finger_length, d)
                col[:, :, j] = pad[:, :, sp].any(2) | root[:, :, sr].any(2) | close[:, :, sf].any(2)

            # contacts: own points in the finger band, nested slabs x <= d
            bo = (band & own).astype(np.float32)
            if bo.any():
                No = geom.normals[near].astype(np.float32)[mi]           # (K, 3) (others unused)
                NU = (No * y0[vi]).sum(1)
                NW = (No * z0[vi]).sum(1)
                NY = cos * NU + sin * NW                                 # (A, K)
                Ye = Y / np.float32(c.contact_eps)
                kp = seg_max((Y + 1) * bo)
                kn = seg_max((1 - Y) * bo)
                cp = seg_max((NY + Ye + 40) * bo)
                cn = seg_max((40 - NY - Ye) * bo)
                q_v = np.zeros((A, Vs, D), np.uint8)
                w_v = np.zeros((A, Vs, D), np.float32)
                for j, d in enumerate(depths):
                    ss = self._segs(bnd, -np.inf, d)
                    KP, KN = kp[:, :, ss].max(2), kn[:, :, ss].max(2)
                    has = KP > 0
                    ymax, ymin = KP - 1, 1 - KN
                    cos_p = cp[:, :, ss].max(2) - 40 - ymax / c.contact_eps
                    cos_n = cn[:, :, ss].max(2) - 40 + ymin / c.contact_eps
                    wd = ymax - ymin
                    ok = has & (wd >= c.min_width) & (wd <= gr.max_grasp_width)
                    cc = np.clip(np.minimum(cos_p, cos_n), 1e-6, 1.0)
                    mu = np.sqrt(1 - cc * cc) / cc
                    mu[np.minimum(cos_p, cos_n) <= 0] = np.inf
                    lvl = np.searchsorted(self.mu_levels, mu - 1e-9) + 1
                    q_v[:, :, j] = np.where(ok & (lvl <= len(self.mu_levels)), lvl, 0)
                    w_v[:, :, j] = np.where(ok, wd, 0)
                quality[vs] = q_v.transpose(1, 0, 2)
                width[vs] = w_v.transpose(1, 0, 2)
        else:
            col = np.zeros((A, Vs, D), bool)

        # ---------------- far (coarse) points: hand housing + approach corridor
        if len(far):
            relf = (geom.coarse_points[far] - g).astype(np.float32)
            Xf, Uf, Wf = ax @ relf.T, y0 @ relf.T, z0 @ relf.T
            hx1 = -gr.hand_front
            hx0 = hx1 - gr.hand_length - gr.approach_dist
            rr = gr.hand_half_width ** 2 + gr.hand_half_height ** 2
            fm = (Xf <= depths.max() + hx1) & (Xf >= depths.min() + hx0) & (Uf * Uf + Wf * Wf <= rr)
            vi, mi = np.nonzero(fm)
            if len(vi):
                bnd = self.far_bounds
                S = len(bnd) + 1
                key = vi.astype(np.int16) * S + np.searchsorted(bnd, Xf[vi, mi]).astype(np.int16)
                order = np.argsort(key, kind="stable")
                vi, mi, key = vi[order], mi[order], key[order]
                counts = np.bincount(key, minlength=Vs * S)
                starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
                idx = np.minimum(starts, len(key) - 1)
                Uk, Wk = Uf[vi, mi], Wf[vi, mi]
                hit = (np.abs(cos * Uk + sin * Wk) < gr.hand_half_width) & \
                      (np.abs(cos * Wk - sin * Uk) < gr.hand_half_height)
                hand = (np.logical_or.reduceat(hit, idx, axis=1) & (counts > 0)).reshape(A, Vs, S)
                for j, d in enumerate(depths):
                    col[:, :, j] |= hand[:, :, self._segs(bnd, d + hx0, d + hx1)].any(2)

        collision[vs] = col.transpose(1, 0, 2) | ~table_free[vs]
        return quality, collision, width

    @staticmethod
    def _segs(bounds: np.ndarray, lo: float, hi: float) -> np.ndarray:
        """Segments (of np.searchsorted(bounds, x)) lying inside [lo, hi]; lo/hi are bounds
        (or -inf/+inf)."""
        i0 = 0 if lo == -np.inf else int(np.searchsorted(bounds, lo - 1e-9)) + 1
        i1 = len(bounds) if hi == np.inf else int(np.searchsorted(bounds, hi - 1e-9))
        return np.arange(i0, i1 + 1)

    # ------------------------------------------------------------------ tolerance
    def tolerance(self, labels: GraspLabels) -> np.ndarray:
        """graspnet-baseline's tolerance on the collision-aware labels (module docstring)."""
        n = len(labels.level)
        lvl = labels.level.reshape(n, int(np.prod(labels.level.shape[1:])))  # (points, grasps), n may be 0
        good_level = int(np.searchsorted(self.mu_levels, TOLERANCE_MU + 1e-9))  # levels 1..this
        good = ((lvl > 0) & (lvl <= good_level)).astype(np.float32)
        tol = np.zeros(good.shape, np.float32)
        for o in np.unique(labels.obj):
            idx = np.flatnonzero(labels.obj == o)
            pts = labels.points[idx].astype(np.float64)
            dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
            g = good[idx]
            t = np.zeros_like(g)
            for r in TOLERANCE_RADII:
                adj = (dist <= r + 1e-9).astype(np.float32)
                ratio = (adj @ g) / adj.sum(axis=1, keepdims=True)
                mask = ratio >= TOLERANCE_POS_RATIO
                if not mask.any():
                    break
                t[mask] = r
            tol[idx] = t
        tol[lvl == 0] = 0
        return tol.reshape(labels.level.shape)
