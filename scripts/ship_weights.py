"""Copies a training run's weights to models/ with the metadata a user needs to trust them.

    python scripts/ship_weights.py --run data/runs/v2 --data data/grasp_v1 --note "..."

Writes models/graspnet_panda.tar ({'model_state_dict'}, what the detector loads by default)
and models/graspnet_panda.json: dataset (scenes per split, seeds), epochs and iterations,
the code revision, every epoch's metrics from the run's log.jsonl, the note, and with
--sim-metrics the sim figures checked on them.
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="train.py --out folder")
    ap.add_argument("--data", type=Path, required=True, help="the dataset it was trained on")
    ap.add_argument("--note", default="", help="what was checked, in plain words")
    ap.add_argument("--reproduce", action="append", default=None,
                    help="one command of the exact recipe, in order (repeat); default: the generic one")
    ap.add_argument("--sim-metrics", type=Path, default=None,
                    help="JSON of the sim figures checked on these weights, kept as sim_metrics")
    ap.add_argument("--code-revision", default=None,
                    help="the commit the run was trained on (default: HEAD, for a run just made)")
    ap.add_argument("--dest", type=Path, default=REPO / "models")
    args = ap.parse_args()
    from graspnet_train.dataset import scene_files

    epochs = [json.loads(line) for line in (args.run / "log.jsonl").read_text().splitlines()]
    splits = {s: [f.stem for f in scene_files(args.data, s)] for s in ("train", "val")}
    revision = args.code_revision or subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    args.dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(args.run / "graspnet_panda.tar", args.dest / "graspnet_panda.tar")
    meta = {"weights": "graspnet_panda.tar", "code_revision": revision,
            "dataset": {"path": str(args.data), "scenes": {s: len(v) for s, v in splits.items()},
                        "scene_files": splits},
            "epochs": len(epochs), "iterations": epochs[-1].get("global_iter", sum(e.get("iters", 0) for e in epochs)),
            "metrics_per_epoch": epochs, "note": args.note,
            "reproduce": args.reproduce or [
                "python scripts/make_dataset.py --out DATA --scenes N --workers 2",
                "python scripts/make_dataset.py --out DATA --scenes M --split val",
                "python scripts/train.py --data DATA --out RUN --epochs E"]}
    if args.sim_metrics is not None:
        meta["sim_metrics"] = json.loads(args.sim_metrics.read_text())
    (args.dest / "graspnet_panda.json").write_text(json.dumps(meta, indent=1))
    print(f"shipped {args.dest / 'graspnet_panda.tar'} with {args.dest / 'graspnet_panda.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
