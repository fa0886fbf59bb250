"""Re-runs the executor's screening offline on a saved snapshot and draws its pictures.

    python scripts/replay_snapshot.py out/demo-.../snapshots/snapshot_<stamp>.npz
    python scripts/replay_snapshot.py FILE --pictures out/replay --params config/grasp_run_params.yaml

Prints the screening report, and whether each candidate's stage matches what the executor
decided when it took the snapshot (free-motion planning is randomised, so a stage that
depends on OMPL can differ between runs).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_harness.run_pictures import render_run_pictures  # noqa: E402
from grasp_run.params import load_params  # noqa: E402
from grasp_run.screening import Planner  # noqa: E402
from grasp_run.snapshot_file import decisions_of, load_snapshot  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("snapshot", type=Path)
    parser.add_argument("--params", type=Path, default=None,
                        help="executor parameter file (default config/grasp_run_params.yaml)")
    parser.add_argument("--pictures", type=Path, default=None, help="write the PNGs here")
    args = parser.parse_args()
    snap, recorded = load_snapshot(args.snapshot)
    result = Planner(load_params(args.params)).select_candidate(snap)
    print(result.report())
    decided = decisions_of(result)
    now = {r["index"]: r["stage"] for r in decided["records"]}
    then = {r["index"]: r["stage"] for r in recorded["records"]}
    differ = {k: (then.get(k), now.get(k)) for k in set(now) | set(then)
              if then.get(k) != now.get(k)}
    print("same decisions as recorded" if not differ else
          "differs from the recording (candidate: recorded -> now): " +
          ", ".join(f"#{k}: {a} -> {b}" for k, (a, b) in sorted(differ.items())))
    if args.pictures:
        for path in render_run_pictures(snap, decided, args.pictures, args.snapshot.stem):
            print(f"picture: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
