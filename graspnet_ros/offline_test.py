"""Offline smoke test of the detector without ROS: ``python -m graspnet_ros.offline_test``.

Feeds a synthetic cube on a table (default) or a cloud file through GraspDetector, with
the shipped weights unless told otherwise, and prints the checkpoint load report, time per
stage, candidate counts through each filter
and the top-3 scores.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from graspnet_ros.grasp_detector import (
    SHIPPED_CHECKPOINT,
    DetectorConfig,
    GraspDetector,
    RandomWeightsRefused,
    default_checkpoint_path,
)
from graspnet_ros.pointcloud import load_cloud_file


def synthetic_cube_cloud(seed: int = 0, n_table: int = 30000, n_cube: int = 12000) -> np.ndarray:
    """A 5 cm cube on a table plane, in the camera optical frame (z forward, ~0.5 m away)."""
    rng = np.random.default_rng(seed)
    table = np.stack([rng.uniform(-0.2, 0.2, n_table), rng.uniform(-0.15, 0.15, n_table),
                      np.full(n_table, 0.55)], axis=1)
    s = 0.05
    faces = []
    per = n_cube // 5
    u, v = rng.uniform(-s / 2, s / 2, (2, per))
    faces.append(np.stack([u, v, np.full(per, 0.55 - s)], axis=1))  # top face, towards camera
    for axis, sign in ((0, -1), (0, 1), (1, -1), (1, 1)):
        w = rng.uniform(-s / 2, s / 2, per)
        depth = rng.uniform(0.55 - s, 0.55, per)
        f = np.zeros((per, 3))
        f[:, axis] = sign * s / 2
        f[:, 1 - axis] = w
        f[:, 2] = depth
        faces.append(f)
    cube = np.concatenate(faces)
    # keep the table points not hidden under the cube
    hidden = (np.abs(table[:, 0]) < s / 2) & (np.abs(table[:, 1]) < s / 2)
    return np.concatenate([table[~hidden], cube]).astype(np.float32)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m graspnet_ros.offline_test", description=__doc__)
    ap.add_argument("--cloud", help="camera-frame cloud, .npy or .ply (default: synthetic cube)")
    ap.add_argument("--checkpoint", help="official checkpoint-rs.tar / checkpoint-kn.tar "
                                         "(default: $GRASPNET_CHECKPOINT, else the shipped "
                                         "models/graspnet_panda.tar)")
    ap.add_argument("--random-weights", action="store_true", help="run on random weights (no checkpoint)")
    ap.add_argument("--raw", action="store_true",
                    help="feed the cloud unchanged when it has num_point points; skip collision and NMS")
    ap.add_argument("--out", help="write the resulting (M, 17) array to this .npy")
    ap.add_argument("--num-point", type=int, default=20000)
    ap.add_argument("--top-k", type=int, default=10)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    args = ap.parse_args(argv)

    ckpt = None if args.random_weights else (args.checkpoint or default_checkpoint_path())
    if ckpt is None and not args.random_weights:
        print(f"error: no checkpoint: the shipped weights are missing ({SHIPPED_CHECKPOINT}) "
              "and neither --checkpoint FILE nor $GRASPNET_CHECKPOINT is given; "
              "pass --random-weights to run on untrained weights", file=sys.stderr)
        return 2
    if ckpt is None:
        print("!" * 72)
        print("!!  WARNING: RANDOM WEIGHTS - scores and poses below are meaningless  !!")
        print("!" * 72)
    cfg = DetectorConfig(num_point=args.num_point, top_k=args.top_k, device=args.device, seed=args.seed,
                         checkpoint_path=ckpt, allow_random_weights=ckpt is None, num_threads=args.threads)
    try:
        det = GraspDetector(cfg)
    except (RandomWeightsRefused, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(det.load_report if det.load_report else "load report: no checkpoint, random weights")
    print(f"device: {det.device}")

    try:
        cloud = load_cloud_file(args.cloud) if args.cloud else synthetic_cube_cloud(args.seed)
    except (ValueError, OSError) as e:
        raise SystemExit(f"cannot read --cloud: {e}") from None
    print(f"cloud: {args.cloud or 'synthetic cube on table'} ({cloud.shape[0]} points)")
    if args.raw and cloud.shape[0] != cfg.num_point:
        print(f"note: --raw needs exactly {cfg.num_point} points; this cloud is voxelised and sampled")
    res = det.detect(cloud, raw=args.raw)

    c = res.counts
    print("counts: input {input}, finite {finite}, sampled {sampled}, decoded {decoded}, "
          "after collision {collision_free}, after NMS {after_nms}, output {output}".format(**c))
    print("time per stage (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in res.timings_ms.items()))
    top = res.grasps.sorted_by_score()[:3]
    print("top-3 scores: " + (", ".join(f"{s:.4f}" for s in top.scores) if len(top) else "none"))
    for i, g in enumerate(top):
        print(f"  #{i}: score {g.score:.4f} width {g.width:.4f} depth {g.depth:.3f} t {np.round(g.translation, 4)} "
              f"approach {np.round(g.approach, 3)}")
    if args.out:
        np.save(args.out, res.grasps.to_array())
        print(f"wrote {len(res.grasps)} x 17 to {args.out}")
    if ckpt is None:
        print("WARNING: these results come from RANDOM WEIGHTS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
