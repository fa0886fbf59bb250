"""Seeded clutter scenes: N objects drawn from families, 'packed' (standing, spaced) or 'pile' (dropped)."""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from panda_sim.world import (
    EVAL_MESH_IDS,
    Family,
    ObjectSpec,
    TableSpec,
    World,
    load_families,
    object_vertices,
    random_urdf_path,
)

ARRANGEMENTS = ("packed", "pile")


@dataclass(frozen=True)
class ClutterRegion:
    """Where clutter goes [m, world]. The defaults keep objects in the observation camera's
    view (x 0.13..0.64, y -0.19..0.19 on the table) and beyond x = 0.35, where the hand
    hanging at x = 0.307 no longer hides them."""

    x_range: tuple[float, float] = (0.34, 0.58)
    y_range: tuple[float, float] = (-0.17, 0.17)
    pile_center: tuple[float, float] = (0.45, 0.0)
    pile_radius: float = 0.035     # xy spread of the drop points
    gap_m: float = 0.012           # free space between packed footprints


def _draw_spec(fam: Family, i: int, rng: np.random.Generator) -> ObjectSpec:
    hue = rng.random()
    rgba = (*colorsys.hsv_to_rgb(hue, 0.75, 0.9), 1.0)
    mass = float(rng.uniform(*fam.mass_kg))
    name = f"{fam.name}_{i:02d}"
    # the packed arrangement turns each object about world z from this orientation
    rpy = (np.pi / 2, 0.0, 0.0) if fam.lying else (0.0, 0.0, 0.0)
    if fam.shape == "box":
        size = (rng.uniform(*fam.size_xy), rng.uniform(*fam.size_xy), rng.uniform(*fam.size_z))
        return ObjectSpec(name, "box", size, (0, 0, 0), rpy, mass_kg=mass,
                          lateral_friction=fam.lateral_friction, rgba=rgba)
    if fam.shape == "cylinder":
        d = rng.uniform(*fam.size_xy)
        size = (d, d, rng.uniform(*fam.size_z))
        return ObjectSpec(name, "cylinder", size, (0, 0, 0), rpy, mass_kg=mass,
                          lateral_friction=fam.lateral_friction, rgba=rgba)
    mesh_id = int(rng.integers(fam.mesh_ids[0], fam.mesh_ids[1] + 1))
    s = float(rng.uniform(*fam.size_max))
    return ObjectSpec(f"{name}_rand{mesh_id:03d}", "mesh", (s, s, s), (0, 0, 0), mass_kg=mass,
                      lateral_friction=fam.lateral_friction, rgba=rgba, mesh=random_urdf_path(mesh_id))


def generate_clutter(arrangement: str, num_objects: int, seed: int,
                     families: list[Family] | None = None, region: ClutterRegion = ClutterRegion(),
                     table: TableSpec = TableSpec(), allow_eval_meshes: bool = False,
                     max_tries: int = 2000) -> World:
    """Initial (unsettled) placement of a clutter scene; same arguments give the same world.

    packed: upright (or lying, for a lying family) with a random yaw, footprints (bounding
    circles) at least gap_m apart, bottoms 1 mm above the table. pile: random orientations over a small disc, at stacked
    heights so nothing overlaps; build_clutter drops them one by one onto the pile.
    Meshes from random_urdfs 800-999 are refused unless allow_eval_meshes (held out).
    """
    if arrangement not in ARRANGEMENTS:
        raise ValueError(f"arrangement must be one of {ARRANGEMENTS}, got '{arrangement}'")
    if num_objects < 1:
        raise ValueError("num_objects must be at least 1")
    families = families or load_families()
    if not allow_eval_meshes:
        for f in families:
            if f.shape == "mesh" and f.mesh_ids[1] >= EVAL_MESH_IDS[0]:
                raise ValueError(f"family '{f.name}' draws random_urdfs {f.mesh_ids}: ids "
                                 f"{EVAL_MESH_IDS[0]}-{EVAL_MESH_IDS[1]} are reserved for evaluation")
    rng = np.random.default_rng(seed)
    w = np.array([f.weight for f in families], float)
    picks = rng.choice(len(families), size=num_objects, p=w / w.sum())
    specs = [_draw_spec(families[k], i, rng) for i, k in enumerate(picks)]
    for _ in range(50):  # whole layouts: a crowded early draw can block later objects
        try:
            return _place(arrangement, specs, rng, region, table, max_tries, seed)
        except _NoRoom:
            continue
    raise ValueError(f"cannot pack {num_objects} objects into the region (seed {seed}); "
                     f"use fewer objects or 'pile'")


class _NoRoom(Exception):
    pass


def _place(arrangement, specs, rng, region, table, max_tries, seed) -> World:
    placed: list[tuple[float, float, float]] = []  # x, y, footprint radius
    z_next = table.top_z + 0.02
    for spec in specs:
        if arrangement == "packed":
            rot = (Rotation.from_euler("z", rng.uniform(-np.pi, np.pi))
                   * Rotation.from_euler("xyz", spec.rpy))
        else:
            rot = Rotation.random(random_state=rng)
        v = object_vertices(spec) @ rot.as_matrix().T
        r = float(np.linalg.norm(v[:, :2], axis=1).max())
        spec.rpy = tuple(rot.as_euler("xyz"))
        if arrangement == "packed":
            # Vectorised rejection sampling; of the candidates that clear every placed
            # footprint take the one nearest the region centre, so the scene packs densely
            # (gap_m apart) instead of leaving no room for the last objects.
            xs = rng.uniform(region.x_range[0] + r, region.x_range[1] - r, max_tries)
            ys = rng.uniform(region.y_range[0] + r, region.y_range[1] - r, max_tries)
            ok = np.ones(max_tries, bool)
            for px, py, pr in placed:
                ok &= np.hypot(xs - px, ys - py) >= r + pr + region.gap_m
            if not ok.any():
                raise _NoRoom()
            cx, cy = np.mean(region.x_range), np.mean(region.y_range)
            k = int(np.argmin(np.where(ok, np.hypot(xs - cx, ys - cy), np.inf)))
            x, y = float(xs[k]), float(ys[k])
            placed.append((x, y, r))
            spec.position = (x, y, table.top_z + 0.001 - float(v[:, 2].min()))
        else:
            a, d = rng.uniform(0, 2 * np.pi), region.pile_radius * np.sqrt(rng.random())
            x, y = region.pile_center[0] + d * np.cos(a), region.pile_center[1] + d * np.sin(a)
            spec.position = (x, y, z_next - float(v[:, 2].min()))
            z_next += float(v[:, 2].max() - v[:, 2].min()) + 0.01
    return World(f"clutter_{arrangement}_{len(specs)}_{seed}", table, specs)


def _half_height(spec: ObjectSpec) -> float:
    """Distance from the body origin down to the object's lowest point at its rpy [m]."""
    v = object_vertices(spec) @ Rotation.from_euler("xyz", spec.rpy).as_matrix().T
    return float(-v[:, 2].min())


def build_clutter(scene, arrangement: str, num_objects: int, seed: int, **kw) -> World:
    """Loads a generated clutter world into a Scene and lets physics settle it. Objects that
    roll off the table are removed. Returns the world with settled poses written back."""
    world = generate_clutter(arrangement, num_objects, seed, table=scene.table or TableSpec(), **kw)
    if arrangement == "packed":
        scene.load_world(world)
        scene.settle(max_steps=720)
    else:
        # One at a time, released 1 cm above the pile's current top: a low drop keeps the
        # pile compact (a tall stack released at once scatters objects off the view).
        scene.load_world(World(world.name, world.table, []))
        for spec in world.objects:
            tops = [g["top_z"] for g in scene.ground_truth()] or [world.table.top_z]
            lift = max(tops) + 0.01 - (spec.position[2] - _half_height(spec))
            spec.position = (spec.position[0], spec.position[1], spec.position[2] + lift)
            scene.add_object(spec)
            scene.settle(max_steps=240, min_steps=60)
        scene.settle(max_steps=1200)
    top = world.table.top_z
    kept = []
    for spec in world.objects:
        T = scene.object_pose(spec.name)
        if T[2, 3] < top or not (world.table.x_range[0] < T[0, 3] < world.table.x_range[1]):
            scene.remove_object(spec.name)
            continue
        spec.position = tuple(T[:3, 3])
        spec.rpy = tuple(Rotation.from_matrix(T[:3, :3]).as_euler("xyz"))
        kept.append(spec)
    world.objects = kept
    return world
