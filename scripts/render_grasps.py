#!/usr/bin/env python3
"""Render a cloud and its grasps to a PNG, headless (no display needed).

    python scripts/render_grasps.py --cloud cloud.npy --grasps grasps.npy --out grasps.png

--cloud is a .npy (N x >=3) or .ply; --grasps an (M, 17) graspnetAPI-layout .npy (what
``python -m graspnet_ros.offline_test --out`` writes). World up defaults to +z
(panda_link0); for a camera optical-frame cloud such as offline_test's synthetic cube,
pass --up=-z (the camera looks down at the table along +z; write it with "=").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspnet_ros.pictures import render_grasps_png  # noqa: E402
from graspnet_ros.pointcloud import load_cloud_file  # noqa: E402

_AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


def parse_size(text: str) -> tuple[int, int]:
    w, h = (int(v) for v in text.lower().split("x"))
    return w, h


def parse_up(text: str) -> tuple[float, float, float]:
    """'z', '-z', 'x', '-y', ... or 'a,b,c'."""
    t = text.strip().lower()
    sign = -1.0 if t.startswith("-") else 1.0
    if t.lstrip("+-") in _AXES:
        return tuple(sign * v for v in _AXES[t.lstrip("+-")])
    parts = [float(v) for v in t.split(",")]
    if len(parts) != 3 or not any(parts):
        raise argparse.ArgumentTypeError(f"--up must be an axis like -z or three numbers a,b,c: {text!r}")
    return tuple(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cloud", required=True, help=".npy (N x >=3) or .ply point cloud")
    ap.add_argument("--grasps", required=True, help="(M, 17) grasp array, .npy")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--title", default=None, help="figure title (default: the grasp file's name)")
    ap.add_argument("--top-k", type=int, default=10, help="grippers drawn (best by score)")
    ap.add_argument("--up", type=parse_up, default=(0.0, 0.0, 1.0),
                    help="world up: z (default), --up=-z, --up=-y, a,b,c")
    ap.add_argument("--size", type=parse_size, default=(1600, 760), help="image size WxH in pixels")
    ap.add_argument("--no-crop", action="store_true", help="draw the whole cloud, not just around the grasps")
    args = ap.parse_args(argv)

    try:
        cloud = load_cloud_file(args.cloud)
    except (ValueError, OSError) as e:
        raise SystemExit(f"cannot read --cloud: {e}") from None
    grasps = np.load(args.grasps)
    path = render_grasps_png(cloud, grasps, args.out, title=args.title or Path(args.grasps).name,
                             top_k=args.top_k, up=args.up, crop_margin_m=None if args.no_crop else 0.06,
                             size_px=args.size)
    print(f"wrote {path} ({len(cloud)} points, {min(len(grasps), args.top_k)} of {len(grasps)} grasps drawn)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
