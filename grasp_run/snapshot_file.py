"""What the executor snapshotted and decided, as one .npz file that can be replayed offline.

A failing pick can be kept, shared and turned into a test: `scripts/replay_snapshot.py`
re-runs screening on the file and draws its pictures. Arrays: the world-frame cloud [m], the
start joint state [rad], the candidates (R, t, depth, network width, score); `decisions` is a
JSON string with the notes and each candidate's stage, reason and width table.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.screening import ScreeningResult
from grasp_run.snapshot import Snapshot
from grasp_run.width_scan import WidthResult, WidthRow


def decisions_of(result: ScreeningResult) -> dict:
    """The screening outcome as plain data (JSON-able)."""
    def width(rec):
        if rec.width is None:
            return None
        w = rec.width
        return {"width_m": w.width_m, "reason": w.reason,
                "plateau_start_r_m": w.plateau_start_r_m, "plateau_end_r_m": w.plateau_end_r_m,
                "piece_only": w.piece_only,
                "rows": [[r.r_m, r.n_points, r.span_m] for r in w.rows]}
    return {"selected": None if result.selection is None else result.selection.index,
            "records": [{"index": r.index, "score": r.score, "width_net_m": r.width_net_m,
                         "stage": r.stage, "reason": r.reason, "width": width(r),
                         "centred_m": r.centred_m}
                        for r in result.records]}


def width_result_from_dict(d: dict) -> WidthResult:
    """Inverse of the width entry of decisions_of()."""
    return WidthResult(d["width_m"], d["reason"], [WidthRow(r, int(n), s) for r, n, s in d["rows"]],
                       d["plateau_start_r_m"], d["plateau_end_r_m"], d.get("piece_only", False))


def save_snapshot(path: str | Path, snap: Snapshot, result: ScreeningResult,
                  stamp_ns: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c = snap.candidates
    decisions = {"stamp_ns": stamp_ns, "notes": list(snap.notes), **decisions_of(result)}
    np.savez_compressed(
        path, cloud_world=np.asarray(snap.cloud_world, dtype=np.float32),
        q_start=np.asarray(snap.q_start, dtype=float),
        cand_R=np.array([x.R for x in c]).reshape(-1, 3, 3),
        cand_t=np.array([x.t for x in c]).reshape(-1, 3),
        cand_depth_m=np.array([x.depth_m for x in c]),
        cand_width_net_m=np.array([x.width_net_m for x in c]),
        cand_score=np.array([x.score for x in c]),
        decisions=np.array(json.dumps(decisions)))
    return path


def load_snapshot(path: str | Path) -> tuple[Snapshot, dict]:
    """The Snapshot to screen again, and the decisions recorded when it was taken."""
    with np.load(path, allow_pickle=False) as f:
        candidates = [GraspCandidateIn(R, t, float(d), float(w), float(s)) for R, t, d, w, s in
                      zip(f["cand_R"], f["cand_t"], f["cand_depth_m"], f["cand_width_net_m"],
                          f["cand_score"])]
        decisions = json.loads(str(f["decisions"]))
        snap = Snapshot(f["cloud_world"].astype(float), f["q_start"], candidates,
                        tuple(decisions.get("notes", ())))
    return snap, decisions
