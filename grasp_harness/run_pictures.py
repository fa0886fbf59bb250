"""The two pictures of one screening: the snapshot cloud with its candidates, and each
screened candidate's width scan s(r) with the plateau marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_harness.width_plot import plot_width_scans
from grasp_run.snapshot import Snapshot
from grasp_run.snapshot_file import width_result_from_dict
from graspnet_ros.grasp_rows import make_rows
from graspnet_ros.pictures import render_grasps_png


def candidate_rows(snap: Snapshot) -> np.ndarray:
    """(K, 17) grasp rows of the snapshot's candidates, with the network's widths."""
    c = snap.candidates
    return make_rows([x.score for x in c], [x.width_net_m for x in c], [x.depth_m for x in c],
                     np.array([x.R for x in c]).reshape(-1, 3, 3), np.array([x.t for x in c]).reshape(-1, 3))


def render_run_pictures(snap: Snapshot, decisions: dict, out_dir: str | Path,
                        stem: str = "run") -> list[Path]:
    """Writes <stem>_grasps.png and <stem>_width_scans.png into out_dir; returns their paths.

    `decisions` is snapshot_file.decisions_of(result), or what load_snapshot() returns.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    chosen = ("none feasible" if decisions["selected"] is None
              else f"#{decisions['selected']} chosen")
    paths = [Path(render_grasps_png(
        snap.cloud_world, candidate_rows(snap), out_dir / f"{stem}_grasps.png",
        title=f"snapshot cloud (world) and {len(snap.candidates)} candidates; {chosen}",
        top_k=len(snap.candidates)))]
    scanned = [r for r in decisions["records"] if r["width"] is not None]
    if scanned:
        paths.append(Path(plot_width_scans(
            [width_result_from_dict(r["width"]) for r in scanned],
            out_dir / f"{stem}_width_scans.png",
            labels=[f"#{r['index']} (score {r['score']:.3f}): {r['stage']}"
                    + (", grasped piece alone" if r["width"].get("piece_only") else "")
                    for r in scanned])))
    return paths
