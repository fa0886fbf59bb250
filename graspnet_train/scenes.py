"""Seeded random table scenes: complete geometry for labels + eye-in-hand camera views.

One scene = one seed: panda_sim's clutter generator (1-8 objects from worlds/families.yaml,
'packed' = standing upright, 'pile' = dropped with random orientations, so lying too) is
built and settled in pybullet; the settled poses give the complete geometry (surface
samples of every object with outward normals: primitives analytically, meshes from their
triangles); the eye-in-hand camera renders depth + segmentation from several arm poses
around the observation pose (PandaKinematics.camera_pose(q)) with the sim's RealSense-like
intrinsics and stereo noise; the clouds are cropped in world with the detector's box,
brought back to the camera frame and voxel-downsampled (0.005 m) as the detector does.
Grasp points (1.2 cm apart on the surfaces, visible in at least one view, not on the table)
are labelled by labels.GraspLabeler against the whole scene.

random_urdfs 800-999 are reserved as unseen evaluation objects: `check_training_world`
refuses any of them unless the scene is generated with split="unseen", and such scenes are
tagged so dataset.py refuses to train on them.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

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


def obj_faces(path) -> np.ndarray:
    """(F, 3) vertex indices (0-based) of an OBJ's faces, polygons fan-triangulated."""
    faces = []
    for line in open(path):
        if line.startswith("f "):
            idx = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
            for k in range(1, len(idx) - 1):
                faces.append((idx[0], idx[k], idx[k + 1]))
    return np.asarray(faces, dtype=np.int64)


# ----------------------------------------------------------------------------- held-out objects

EVAL_MESH_FIRST = 800  # random_urdfs 800-999: unseen evaluation objects, never for training


class EmptySceneError(RuntimeError):
    """A seed whose scene has nothing to learn grasps from (no object stayed on the table, or
    no grasp point is visible above it, e.g. a 1 mm thin plate): make_dataset skips it."""


class HeldOutObjectError(ValueError):
    """A held-out evaluation mesh (random_urdfs 800-999) where training data was asked for."""


def mesh_id_of(mesh: str | None) -> int | None:
    """The random_urdfs number in a mesh path ('random_urdfs/042/042.urdf' -> 42), else None."""
    if not mesh:
        return None
    parts = Path(mesh).parts
    if "random_urdfs" in parts:
        i = parts.index("random_urdfs")
        if i + 1 < len(parts) and parts[i + 1].isdigit():
            return int(parts[i + 1])
    return None


def check_training_world(world) -> None:
    """Raises HeldOutObjectError if any object of the world is a held-out mesh."""
    for spec in world.objects:
        mid = mesh_id_of(getattr(spec, "mesh", None))
        if mid is not None and mid >= EVAL_MESH_FIRST:
            raise HeldOutObjectError(f"object '{spec.name}' uses random_urdfs/{mid:03d}: ids "
                                     f"{EVAL_MESH_FIRST}-999 are reserved for evaluation")


# ----------------------------------------------------------------------------- config

@dataclass
class SceneConfig:
    """Everything that defines a generated scene besides its seed."""

    min_objects: int = 1
    max_objects: int = 8
    pile_prob: float = 0.5          # 'pile' (random orientations) vs 'packed' (upright)
    num_views: int = 8              # camera views per scene; view 0 is the observation pose
    joint_noise: tuple[float, ...] = (0.35, 0.25, 0.35, 0.30, 0.35, 0.30, 0.8)  # rad, uniform +-
    surface_spacing: float = 0.005  # dense surface samples for contacts / collisions [m]
    grasp_spacing: float = 0.012    # grasp points on the surfaces [m] (seeds are ~1.5 cm apart)
    visible_dist: float = 0.01      # a grasp point is visible if a cloud point lies this close
    voxel_size: float = 0.005       # cloud voxel grid, as the detector
    crop: tuple[float, float, float, float, float, float] = (-0.10, 0.80, -0.35, 0.35, 0.19, 0.60)
    noise: bool = True              # the sim's stereo depth noise (config/sim_params.yaml)
    noise_sigma_px: float = 0.08
    noise_baseline_m: float = 0.05
    split: str = "train"            # train | val (seen objects) | unseen (random_urdfs 800-999)
    # Multiplies the draw weight of families by name, e.g. {"mesh": 3.0}: sparse scenes of
    # 1-2 objects with meshes favoured show flat objects alone, which crowded scenes never do.
    family_weights: dict[str, float] = field(default_factory=dict)
    # The object-family lists drawn from (worlds/<name>.yaml), e.g. ("families",
    # "flat_families") adds plates and lying cylinders under 20 mm to the training mix.
    family_lists: tuple[str, ...] = ("families",)

    def __post_init__(self):
        if self.split not in ("train", "val", "unseen"):
            raise ValueError(f"split must be train, val or unseen, got '{self.split}'")
        if not 1 <= self.min_objects <= self.max_objects:
            raise ValueError(f"need 1 <= min_objects <= max_objects, got {self.min_objects}, {self.max_objects}")
        if any(w < 0 for w in self.family_weights.values()):
            raise ValueError(f"family weights must be >= 0, got {self.family_weights}")
        self.family_weights = {str(k): float(v) for k, v in self.family_weights.items()}
        self.joint_noise = tuple(self.joint_noise)
        self.crop = tuple(self.crop)
        self.family_lists = tuple(self.family_lists)
        if not self.family_lists:
            raise ValueError("family_lists must name at least one worlds/<name>.yaml")


def scene_families(cfg: SceneConfig) -> list:
    """The panda_sim Families a scene of `cfg` draws from, weighted by cfg.family_weights."""
    from panda_sim.world import WORLDS_DIR, load_families

    families = [f for name in cfg.family_lists for f in load_families(WORLDS_DIR / f"{name}.yaml")]
    names = [f.name for f in families]
    if len(set(names)) != len(names):
        raise ValueError(f"family lists {cfg.family_lists} name a family twice: {names}")
    if cfg.split == "unseen":
        # unseen objects: held-out meshes only, plus the primitives of the training families
        families = load_families(WORLDS_DIR / "eval_families.yaml") + [f for f in families if f.shape != "mesh"]
    return weighted_families(families, cfg.family_weights)


def weighted_families(families: list, weights: dict[str, float]) -> list:
    """The families with their draw weights multiplied by `weights` (by family name)."""
    unknown = set(weights) - {f.name for f in families}
    if unknown:
        raise ValueError(f"unknown families {sorted(unknown)}; the families are "
                         f"{[f.name for f in families]}")
    out = [replace(f, weight=f.weight * weights.get(f.name, 1.0)) for f in families]
    if sum(f.weight for f in out) <= 0:
        raise ValueError(f"family weights {weights} leave nothing to draw")
    return out


# ----------------------------------------------------------------------------- geometry of a world

def object_surface(spec, T_world_body: np.ndarray, spacing: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """World-frame surface samples and outward normals of one panda_sim ObjectSpec."""
    if spec.shape == "box":
        p, n = sample_box_surface(spec.size, spacing)
    elif spec.shape == "cylinder":
        p, n = sample_cylinder_surface(spec.size[0], spec.size[2], spacing)
    else:
        from panda_sim.world import mesh_scale, mesh_source

        src = mesh_source(spec.mesh)
        verts = (src.vertices - src.bbox_center) * mesh_scale(spec)
        p, n = sample_mesh_surface(verts, obj_faces(src.obj), spacing, rng)
    R = T_world_body[:3, :3]
    return p @ R.T + T_world_body[:3, 3], n @ R.T


# ----------------------------------------------------------------------------- camera

def render_view(client: int, T_world_cam: np.ndarray, intr, body_to_obj: dict[int, int],
                noise, rng: np.random.Generator, near: float = 0.05, far: float = 3.0,
                min_range: float = 0.10, max_range: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Depth + segmentation through the sim's camera model -> camera-frame points (N, 3)
    float32 and their object index (N,) int (-1: table, robot, floor)."""
    import pybullet as p

    from panda_sim.depth_camera import buffer_to_depth, projection_matrix, view_matrix

    _, _, _, buf, seg = p.getCameraImage(intr.width, intr.height, view_matrix(T_world_cam),
                                         projection_matrix(intr, near, far), renderer=p.ER_TINY_RENDERER,
                                         shadow=0, physicsClientId=client)
    buf = np.reshape(np.asarray(buf, dtype=np.float32), (intr.height, intr.width))
    seg = np.reshape(np.asarray(seg, dtype=np.int64), (intr.height, intr.width))
    depth = buffer_to_depth(buf, near, far)
    depth = noise.apply(depth, intr.fx, rng)
    v, u = np.indices(depth.shape)
    ok = np.isfinite(depth) & (depth >= min_range) & (depth <= max_range)
    z = depth[ok]
    pts = np.stack([(u[ok] - intr.cx) * z / intr.fx, (v[ok] - intr.cy) * z / intr.fy, z], axis=1)
    lut = np.full(max(body_to_obj.keys(), default=0) + 2, -1, np.int64)
    for b, o in body_to_obj.items():
        lut[b] = o
    sg = seg[ok]
    obj = np.where((sg >= 0) & (sg < len(lut) - 1), lut[np.clip(sg, 0, len(lut) - 1)], -1)
    return pts.astype(np.float32), obj


def crop_world(points_cam: np.ndarray, T_world_cam: np.ndarray, crop) -> np.ndarray:
    """Mask of camera-frame points inside the world crop box (x0, x1, y0, y1, z0, z1)."""
    w = points_cam @ T_world_cam[:3, :3].T.astype(np.float32) + T_world_cam[:3, 3].astype(np.float32)
    x0, x1, y0, y1, z0, z1 = crop
    return ((w[:, 0] >= x0) & (w[:, 0] <= x1) & (w[:, 1] >= y0) & (w[:, 1] <= y1)
            & (w[:, 2] >= z0) & (w[:, 2] <= z1))


def voxel_with_labels(points: np.ndarray, obj: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """The detector's voxel centroids (ros_common.voxels), plus each voxel's object index:
    the most frequent one among its points (-1 = none)."""
    from ros_common.voxels import voxel_centroids, voxel_groups

    pts = np.asarray(points, dtype=np.float64)
    if len(pts) == 0:
        return pts.astype(np.float32), np.zeros(0, np.int64)
    inv, counts = voxel_groups(pts, voxel)
    cen = voxel_centroids(pts, voxel)
    lab = obj + 1                                   # 0 = background
    nl = int(lab.max()) + 1
    votes = np.bincount(inv * nl + lab, minlength=len(counts) * nl).reshape(len(counts), nl)
    return cen.astype(np.float32), votes.argmax(axis=1) - 1


def sample_view_q(q_obs: np.ndarray, rng: np.random.Generator, noise: tuple[float, ...]) -> np.ndarray:
    from panda_description import ARM_LIMITS

    return ARM_LIMITS.clip(q_obs + rng.uniform(-1, 1, 7) * np.asarray(noise))


def view_ok(T_wc: np.ndarray, targets: np.ndarray, intr, table_z: float) -> bool:
    """Camera looks down at the objects from a sensible height, most targets in the image."""
    if T_wc[2, 2] > -0.5:                       # optical axis at most 60 deg from straight down
        return False
    h = T_wc[2, 3] - table_z
    if not (0.20 <= h <= 0.65):
        return False
    pc = (targets - T_wc[:3, 3]) @ T_wc[:3, :3]
    z = pc[:, 2]
    if (z <= 0.12).any():
        return False
    u = intr.fx * pc[:, 0] / z + intr.cx
    v = intr.fy * pc[:, 1] / z + intr.cy
    inside = (u > 20) & (u < intr.width - 20) & (v > 20) & (v < intr.height - 20)
    return bool(inside.mean() >= 0.5)


# ----------------------------------------------------------------------------- one scene

@dataclass
class SceneData:
    """A generated scene in memory (what save_scene writes)."""

    seed: int
    split: str
    table_z: float
    objects: list[dict]               # name, shape, size, mesh, mesh_id, pose (4x4 list)
    views: list[dict]                 # q (7), T_wc (4x4), cloud (N,3) cam frame, obj (N,)
    labels: object                    # labels.GraspLabels (world frame)
    timings: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)  # the SceneConfig that made it (asdict)


def generate_scene(seed: int, cfg: SceneConfig | None = None, labeler=None, progress=None) -> SceneData:
    """Builds, settles, renders and labels the scene of `seed` (deterministic for a seed)."""
    from graspnet_train.labels import GraspLabeler, SceneGeometry
    from panda_description import PandaKinematics, load_robot_config
    from panda_sim.clutter import build_clutter
    from panda_sim.depth_camera import CameraIntrinsics, DepthNoise
    from panda_sim.scene import Scene
    from panda_sim.world import TableSpec
    from ros_common.voxels import voxel_first_indices

    cfg = cfg or SceneConfig()
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 7])
    unseen = cfg.split == "unseen"
    families = scene_families(cfg)
    robot_cfg = load_robot_config()
    kin = PandaKinematics(robot_cfg)
    scene = Scene(observation_q=robot_cfg.observation_q)
    try:
        scene.set_table(TableSpec())
        n_obj = int(rng.integers(cfg.min_objects, cfg.max_objects + 1))
        arrangement = "pile" if rng.random() < cfg.pile_prob else "packed"
        world = None
        while world is None:
            try:
                world = build_clutter(scene, arrangement, n_obj, seed, families=families,
                                      allow_eval_meshes=unseen)
            except ValueError:
                if n_obj == 1:
                    raise
                n_obj -= 1                               # could not pack that many
        if not unseen:
            check_training_world(world)
        if not world.objects:                            # everything rolled off: empty table
            raise EmptySceneError(f"scene {seed}: no object stayed on the table")
        table_z = world.table.top_z
        t1 = time.perf_counter()

        # complete geometry
        P, N, O, objects = [], [], [], []
        body_to_obj = {}
        for i, spec in enumerate(world.objects):
            T = scene.object_pose(spec.name)
            p, n = object_surface(spec, T, cfg.surface_spacing, rng)
            P.append(p)
            N.append(n)
            O.append(np.full(len(p), i))
            body_to_obj[scene.objects[spec.name].body] = i
            objects.append(dict(name=spec.name, shape=spec.shape, size=list(spec.size), mesh=spec.mesh,
                                mesh_id=mesh_id_of(spec.mesh), pose=T.tolist()))
        P, N, O = np.concatenate(P), np.concatenate(N), np.concatenate(O)
        geom = SceneGeometry(P, N, O, table_z)

        # camera views
        intr = CameraIntrinsics.from_vfov(640, 480, 58.0)
        noise = DepthNoise(cfg.noise, cfg.noise_baseline_m, cfg.noise_sigma_px, 0.0)
        centres = np.array([np.asarray(o["pose"])[:3, 3] for o in objects])
        views = []
        tries = 0
        while len(views) < cfg.num_views:
            q = robot_cfg.observation_q.copy() if not views else sample_view_q(robot_cfg.observation_q, rng,
                                                                               cfg.joint_noise)
            tries += 1
            T_wc = kin.camera_pose(q)
            if views and not view_ok(T_wc, centres, intr, table_z) and tries < 50 * cfg.num_views:
                continue
            scene.reset_robot(q)
            pts, obj = render_view(scene.client, T_wc, intr, body_to_obj, noise, rng)
            keep = crop_world(pts, T_wc, cfg.crop)
            cloud, vobj = voxel_with_labels(pts[keep], obj[keep], cfg.voxel_size)
            views.append(dict(q=q, T_wc=T_wc, cloud=cloud, obj=vobj))
        t2 = time.perf_counter()

        # grasp points: grasp_spacing apart, above the table, visible in some view (on their object)
        from scipy.spatial import cKDTree

        gp_idx = []
        world_clouds = [(v["cloud"] @ v["T_wc"][:3, :3].T + v["T_wc"][:3, 3], v["obj"]) for v in views]
        for i in range(len(objects)):
            idx = np.flatnonzero(O == i)
            idx = idx[voxel_first_indices(P[idx], cfg.grasp_spacing)]
            idx = idx[P[idx, 2] > table_z + 0.004]
            seen = np.zeros(len(idx), bool)
            for wc, wo in world_clouds:
                pts_o = wc[wo == i]
                if len(pts_o):
                    d, _ = cKDTree(pts_o).query(P[idx], distance_upper_bound=cfg.visible_dist)
                    seen |= np.isfinite(d)
            gp_idx.append(idx[seen])
        gp_idx = np.concatenate(gp_idx)
        if not len(gp_idx):
            raise EmptySceneError(f"scene {seed}: no grasp point visible above the table "
                                  f"(objects {[o['name'] for o in objects]})")
        labeler = labeler or GraspLabeler()
        labels = labeler.label(geom, P[gp_idx], O[gp_idx], N[gp_idx], progress=progress)
        t3 = time.perf_counter()
    finally:
        scene.close()
    return SceneData(seed, cfg.split, table_z, objects, views, labels,
                     dict(build_s=t1 - t0, render_s=t2 - t1, label_s=t3 - t2, total_s=t3 - t0,
                          grasp_points=int(len(gp_idx)), arrangement=arrangement),
                     asdict(cfg))


# ----------------------------------------------------------------------------- files

WIDTH_UNIT = 0.0005     # stored widths: uint8 in 0.5 mm (<= 127 mm)
TOLERANCE_UNIT = 0.001  # stored tolerances: uint8 in mm


def scene_path(root, seed: int) -> Path:
    return Path(root) / f"scene_{seed:06d}.npz"


def save_scene(data: SceneData, path) -> None:
    """Writes one scene file atomically (temp file + rename), so a killed run leaves either
    a complete file or none (resumable generation skips complete files)."""
    lab = data.labels
    arrays = dict(
        grasp_points=lab.points.astype(np.float32), grasp_obj=lab.obj.astype(np.int16),
        level=lab.level.astype(np.uint8),
        width=np.clip(np.round(lab.width / WIDTH_UNIT), 0, 255).astype(np.uint8),
        tolerance=np.clip(np.round(lab.tolerance / TOLERANCE_UNIT), 0, 255).astype(np.uint8),
        num_views=np.int64(len(data.views)),
    )
    for k, v in enumerate(data.views):
        arrays[f"view{k}_cloud"] = v["cloud"].astype(np.float32)
        arrays[f"view{k}_obj"] = v["obj"].astype(np.int8)
        arrays[f"view{k}_T_wc"] = np.asarray(v["T_wc"], np.float64)
        arrays[f"view{k}_q"] = np.asarray(v["q"], np.float64)
    meta = dict(seed=data.seed, split=data.split, table_z=data.table_z, objects=data.objects,
                timings=data.timings, config=data.config, label_format="graspnet_train v1",
                width_unit=WIDTH_UNIT, tolerance_unit=TOLERANCE_UNIT)
    arrays["meta"] = np.array(json.dumps(meta))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")  # hidden: not matched by scene_*.npz
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def load_meta(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


def check_same_config(path, cfg: SceneConfig) -> None:
    """Raises ValueError if the scene file at `path` was generated with another SceneConfig
    (resuming would silently mix the two). Files written before configs were stored pass."""
    stored = load_meta(path).get("config")
    if stored is None:
        return
    wanted = json.loads(json.dumps(asdict(cfg)))      # tuples -> lists, as stored
    # a field added after a file was written: the file was made with its default
    default = json.loads(json.dumps(asdict(SceneConfig())))
    stored = {k: stored.get(k, default[k]) for k in wanted}
    diff = {k: (stored[k], v) for k, v in wanted.items() if stored[k] != v}
    if diff:
        shown = ", ".join(f"{k}: file {a} vs asked {b}" for k, (a, b) in sorted(diff.items()))
        raise ValueError(f"{path} was generated with another scene config ({shown}); "
                         f"use another --out or --start-seed")
