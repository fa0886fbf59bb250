"""Executor planning speed on 2 CPU cores: prints medians of IK, OMPL, a Cartesian line,
Ruckig timing and the screening of a feasible top-1 (python benchmarks/bench_planning.py)."""

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_harness import scenes  # noqa: E402
from grasp_run.cartesian import plan_cartesian_line  # noqa: E402
from grasp_run.collision_world import candidate_worlds  # noqa: E402
from grasp_run.free_motion import plan_free_motion  # noqa: E402
from grasp_run.grasp_pose import GraspCandidateIn, prepare  # noqa: E402
from grasp_run.params import load_params  # noqa: E402
from grasp_run.screening import Planner  # noqa: E402
from grasp_run.snapshot import Snapshot  # noqa: E402
from grasp_run.timing import time_joint_path, time_smooth_path  # noqa: E402

TARGETS_MS = {"OMPL PRE_GRASP solve (wall scene)": 100.0, "Cartesian APPROACH line": 50.0,
              "screening + pre-planning, feasible top-1": 1000.0}


def median_ms(fn, n: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), out


def top(center, height, closing=(0, 1, 0)) -> GraspCandidateIn:
    t = np.array([center[0], center[1], scenes.TABLE_Z + height])
    return GraspCandidateIn(scenes.top_grasp_R(closing), t, 0.02, 0.06, 1.0)


def main() -> None:
    params = load_params()
    planner = Planner(params)
    kin, ik = planner.kin, planner.ik
    q_obs = kin.config.observation_q
    rows = []

    cloud = scenes.seed_scene()
    cand = top(scenes.CUBE50["center"], 0.05)
    geo, _ = prepare(cand, params)
    T_hover = geo.pose(geo.hand_R, geo.hover_pos)
    rows.append(("IK per call (seeded, hover pose)",) + median_ms(lambda: ik.solve_one(T_hover, q_obs), 200)[:1])

    wall, cube, start = scenes.wall_scene()
    T0 = np.eye(4)
    T0[:3, :3], T0[:3, 3] = np.diag([1.0, -1.0, -1.0]), start["position"]
    q_start = ik.solve(T0, [q_obs])[0]
    wc = top(cube["center"], 0.04)
    wgeo, _ = prepare(wc, params)
    ww = candidate_worlds(planner.robot, planner.scene(Snapshot(wall, q_start, [wc])), wgeo)
    q_hover = ik.solve(wgeo.pose(wgeo.hand_R, wgeo.hover_pos), [q_start])[0]
    ms, free = median_ms(lambda: plan_free_motion(q_start, q_hover, ww.free, params), 15)
    rows.append(("OMPL PRE_GRASP solve (wall scene)", ms))

    worlds = candidate_worlds(planner.robot, planner.scene(Snapshot(cloud, q_obs, [cand])), geo)
    q_h = ik.solve(T_hover, [q_obs])[0]
    ms, line = median_ms(lambda: plan_cartesian_line(kin, ik, worlds.approach, q_h, geo.grasp_pos,
                                                      geo.hand_R, params, "approach"), 30)
    rows.append((f"Cartesian APPROACH line ({len(line.waypoints)} waypoints)", ms))
    rows.append(("Ruckig: Cartesian line (1-DoF over the spline)",
                 median_ms(lambda: time_smooth_path(line.waypoints, params), 50)[0]))
    rows.append((f"Ruckig: OMPL path ({len(free.waypoints)} waypoints)",
                 median_ms(lambda: time_joint_path(free.waypoints, params), 50)[0]))

    snap = Snapshot(cloud, q_obs, [cand])
    ms, res = median_ms(lambda: planner.select_candidate(snap), 10)
    assert res.selection is not None, res.report()
    rows.append(("screening + pre-planning, feasible top-1", ms))
    snap_w = Snapshot(wall, q_start, [wc])
    ms, res = median_ms(lambda: planner.select_candidate(snap_w), 10)
    assert res.selection is not None, res.report()
    rows.append(("screening + pre-planning, top-1 behind a wall", ms))

    print(f"{'what':55s} {'median':>10s}  target")
    for name, ms in rows:
        target = next((f"<= {v:.0f} ms" for k, v in TARGETS_MS.items() if name.startswith(k)), "")
        print(f"{name:55s} {ms:8.2f} ms  {target}")


if __name__ == "__main__":
    main()
