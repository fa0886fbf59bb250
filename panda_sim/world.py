"""World files (worlds/*.yaml) and object families as plain dataclasses; mesh geometry helpers."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pybullet_data
import yaml

REPO_ROOT = Path(__file__).resolve().parents[1]
WORLDS_DIR = REPO_ROOT / "worlds"
PYBULLET_DATA = Path(pybullet_data.getDataPath())

SHAPES = ("box", "cylinder", "mesh")


@dataclass
class ObjectSpec:
    """One rigid object. Lengths in m, angles in rad, mass in kg, rgba in 0..1.

    size: box = edges along its own x, y, z; cylinder = (diameter, diameter, height);
    mesh = target extents: the mesh is scaled uniformly so that its largest extent equals
    max(size) (a mesh keeps its own proportions).
    position: the body's reference point in world; for primitives their geometric centre,
    for meshes the centre of their bounding box (the mesh origin is offset from it).
    rpy: fixed-axis roll-pitch-yaw of the body in world.
    mesh: a URDF or OBJ path, absolute, relative to the repo, or relative to pybullet_data
    (e.g. "random_urdfs/042/042.urdf").
    """

    name: str
    shape: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass_kg: float = 0.1
    lateral_friction: float = 1.0
    spinning_friction: float = 0.001
    rolling_friction: float = 0.002  # m; stops lying cylinders rolling off the table forever
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    mesh: str | None = None

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"object '{self.name}': shape must be one of {SHAPES}, got '{self.shape}'")
        self.size = tuple(float(s) for s in self.size)
        self.position = tuple(float(s) for s in self.position)
        self.rpy = tuple(float(s) for s in self.rpy)
        self.rgba = tuple(float(s) for s in self.rgba)
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"object '{self.name}': size needs 3 positive lengths, got {self.size}")
        if self.shape == "cylinder" and abs(self.size[0] - self.size[1]) > 1e-9:
            raise ValueError(f"object '{self.name}': a cylinder's size is (diameter, diameter, height)")
        if self.shape == "mesh" and not self.mesh:
            raise ValueError(f"object '{self.name}': a mesh object needs a 'mesh' path (URDF or OBJ)")
        if self.mass_kg <= 0:
            raise ValueError(f"object '{self.name}': mass_kg must be positive")


@dataclass
class TableSpec:
    """A static block from the floor up to top_z [m]; x/y ranges of its top in world [m]."""

    top_z: float = 0.20
    x_range: tuple[float, float] = (0.20, 0.70)
    y_range: tuple[float, float] = (-0.30, 0.30)
    lateral_friction: float = 0.8
    rgba: tuple[float, float, float, float] = (0.72, 0.58, 0.42, 1.0)


@dataclass
class World:
    name: str
    table: TableSpec = field(default_factory=TableSpec)
    objects: list[ObjectSpec] = field(default_factory=list)


def resolve_mesh_path(mesh: str) -> Path:
    """Absolute path of a mesh/URDF given absolute, repo-relative or pybullet_data-relative."""
    p = Path(mesh)
    for cand in (p, REPO_ROOT / p, WORLDS_DIR / p, PYBULLET_DATA / p):
        if cand.is_file():
            return cand.resolve()
    raise FileNotFoundError(f"mesh '{mesh}' not found (tried absolute, repo, worlds/, pybullet_data)")


def _obj_vertices(path: Path) -> np.ndarray:
    verts = [list(map(float, line.split()[1:4])) for line in open(path) if line.startswith("v ")]
    if not verts:
        raise ValueError(f"{path}: no vertices")
    return np.asarray(verts)


@dataclass(frozen=True)
class MeshSource:
    """What a mesh object is built from: the OBJ collision mesh and its vertices in the
    body frame at scale 1 (URDF mesh scale and collision origin applied)."""

    urdf: Path | None
    obj: Path
    vertices: np.ndarray  # (N, 3) m, in the URDF link frame (or OBJ frame) at scale 1
    file_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # the URDF's mesh scale
    origin_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the URDF's collision origin

    @property
    def bbox_center(self) -> np.ndarray:
        return 0.5 * (self.vertices.min(0) + self.vertices.max(0))

    @property
    def extents(self) -> np.ndarray:
        return self.vertices.max(0) - self.vertices.min(0)


@lru_cache(maxsize=2048)
def mesh_source(mesh: str) -> MeshSource:
    """Reads a URDF (first collision mesh, its scale and origin xyz) or an OBJ."""
    path = resolve_mesh_path(mesh)
    if path.suffix.lower() == ".obj":
        return MeshSource(None, path, _obj_vertices(path))
    if path.suffix.lower() != ".urdf":
        raise ValueError(f"{path}: mesh objects must be .urdf or .obj")
    root = ET.parse(path).getroot()
    col = root.find(".//collision")
    node = col.find("./geometry/mesh") if col is not None else None
    if node is None:
        raise ValueError(f"{path}: no <collision><geometry><mesh> element")
    obj = (path.parent / node.get("filename")).resolve()
    scale = np.array([float(s) for s in node.get("scale", "1 1 1").split()])
    origin = col.find("./origin")
    xyz = (np.array([float(s) for s in origin.get("xyz", "0 0 0").split()]) if origin is not None
           else np.zeros(3))
    # URDF collision rpy is zero for random_urdfs; a rotated one would need the full pose.
    return MeshSource(path, obj, _obj_vertices(obj) * scale + xyz, tuple(scale), tuple(xyz))


def mesh_scale(spec: ObjectSpec) -> float:
    """Uniform scale that makes the mesh's largest extent equal max(spec.size)."""
    return float(max(spec.size) / mesh_source(spec.mesh).extents.max())


def object_vertices(spec: ObjectSpec) -> np.ndarray:
    """Corner/outline points of the object in its body frame [m] (for footprints, top_z)."""
    if spec.shape == "box":
        h = np.asarray(spec.size) / 2
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if spec.shape == "cylinder":
        r, hz = spec.size[0] / 2, spec.size[2] / 2
        a = np.linspace(0, 2 * math.pi, 48, endpoint=False)
        ring = np.stack([r * np.cos(a), r * np.sin(a)], 1)
        return np.concatenate([np.c_[ring, np.full(48, -hz)], np.c_[ring, np.full(48, hz)]])
    src = mesh_source(spec.mesh)
    # The body frame sits at the scaled bounding-box centre (see ObjectSpec.position).
    return (src.vertices - src.bbox_center) * mesh_scale(spec)


def spec_dimensions(spec: ObjectSpec) -> tuple[float, float, float]:
    """SimObject.dimensions: primitives their size; meshes the scaled extents (own axes)."""
    if spec.shape == "mesh":
        return tuple(float(e) for e in mesh_source(spec.mesh).extents * mesh_scale(spec))
    return spec.size


def _parse_object(raw: dict, where: str) -> ObjectSpec:
    raw = dict(raw)
    if "yaw" in raw:  # shorthand for a turn about world z
        raw["rpy"] = (0.0, 0.0, float(raw.pop("yaw")))
    if "friction" in raw:
        raw["lateral_friction"] = raw.pop("friction")
    if "mass" in raw:
        raw["mass_kg"] = raw.pop("mass")
    try:
        return ObjectSpec(**raw)
    except TypeError as e:
        raise ValueError(f"{where}: {e}") from None


def load_world(name_or_path: str | Path, worlds_dir: Path = WORLDS_DIR) -> World:
    """Loads worlds/<name>.yaml (or a path). Objects standing on the table may give
    `z: on_table` to sit exactly on the table top (bottom face at table.top_z)."""
    path = Path(name_or_path)
    if not path.suffix:
        path = Path(worlds_dir) / f"{name_or_path}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"world '{name_or_path}' not found ({path})")
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    table = TableSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in (raw.get("table") or {}).items()})
    objects = []
    for i, o in enumerate(raw.get("objects") or []):
        o = dict(o)
        pos = list(o.get("position", []))
        on_table = len(pos) == 3 and pos[2] == "on_table"
        if on_table:
            pos[2] = 0.0
        o["position"] = pos
        spec = _parse_object(o, f"{path}: objects[{i}]")
        if on_table:
            from scipy.spatial.transform import Rotation

            v = object_vertices(spec) @ Rotation.from_euler("xyz", spec.rpy).as_matrix().T
            spec.position = (spec.position[0], spec.position[1], table.top_z - float(v[:, 2].min()))
        objects.append(spec)
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: object names must be unique, got {names}")
    return World(raw.get("name", path.stem), table, objects)


# ----------------------------------------------------------------------------- families

@dataclass
class Family:
    """An object family for the clutter generator. Sizes in m, mass in kg.

    box: edges x, y drawn from size_xy, height from size_z; cylinder: diameter from
    size_xy, height from size_z; mesh: largest extent from size_max, mesh drawn from
    pybullet_data/random_urdfs/NNN/NNN.urdf with NNN in mesh_ids. lying: a cylinder (or
    box) is laid on its side, its size_z axis horizontal, before its random yaw.
    mesh_ids defaults to 0..799: ids 800..999 are reserved as unseen evaluation objects
    and are never drawn for training/clutter unless a family names them explicitly.
    """

    name: str
    shape: str
    weight: float = 1.0
    size_xy: tuple[float, float] = (0.03, 0.07)
    size_z: tuple[float, float] = (0.03, 0.10)
    size_max: tuple[float, float] = (0.05, 0.08)
    mass_kg: tuple[float, float] = (0.05, 0.2)
    lateral_friction: float = 1.0
    mesh_ids: tuple[int, int] = (0, 799)  # inclusive; 800-999 = held-out evaluation set
    lying: bool = False

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"family '{self.name}': shape must be one of {SHAPES}")
        self.mesh_ids = tuple(int(i) for i in self.mesh_ids)
        if not (0 <= self.mesh_ids[0] <= self.mesh_ids[1] <= 999):
            raise ValueError(f"family '{self.name}': mesh_ids must lie in 0..999")
        if self.lying and self.shape == "mesh":
            raise ValueError(f"family '{self.name}': a mesh keeps its own orientation (lying "
                             f"is for boxes and cylinders)")


EVAL_MESH_IDS = (800, 999)


def random_urdf_path(i: int) -> str:
    return f"random_urdfs/{i:03d}/{i:03d}.urdf"


def load_families(path: str | Path = WORLDS_DIR / "families.yaml") -> list[Family]:
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    fams = []
    for name, fam in (raw.get("families") or {}).items():
        fam = {k: tuple(v) if isinstance(v, list) else v for k, v in fam.items()}
        fams.append(Family(name=name, **fam))
    if not fams:
        raise ValueError(f"{path}: no families")
    return fams
