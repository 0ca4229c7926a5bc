"""How far the controller's stereo gaze lands from the recorded one, per task group, in mm.

    python scripts/vergence_probe.py DATA [--holds 0 0.25 0.5 1] [--every 3]

For every `--every`-th episode of a dataset with depth, derives the right gaze from the
recorded left gaze and the recorded depth as the controller does (`daa.vergence`, for
each fixation hold; 0 = the depth measured anew every step) and prints the distance
between the point it triangulates to and the point the recorded stereo gaze triangulates
to (medians, 90th percentiles, share over 50 mm). This is how docs/training.md §7 found
that a depth measured every step lands on the arm in front of the object.
"""

from __future__ import annotations

import argparse

import numpy as np

from daa.data.reader import DaaDataset
from daa.data.schema import DEPTH_LEFT, GAZE
from daa.geometry import triangulate_gaze
from daa.vergence import FALLBACK_DEPTH, stereo_gaze_track


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data")
    p.add_argument("--holds", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0])
    p.add_argument("--every", type=int, default=3, help="every n-th episode (default 3)")
    p.add_argument("--side-frac", type=float, default=0.2)
    args = p.parse_args()
    ds = DaaDataset(args.data)
    if not ds.schema.depth:
        raise SystemExit(f"{args.data}: the dataset has no {DEPTH_LEFT}")
    cal = ds.calibration
    camera = np.array([cal.left.fx, cal.left.fy, cal.left.cx, cal.left.cy, cal.left.width,
                       cal.left.height, cal.baseline])
    world_from_left = np.asarray(cal.world_from_left, np.float64)
    errors: dict[float, dict[str, list[float]]] = {h: {} for h in args.holds}
    for ep in range(0, ds.num_episodes, args.every):
        gaze = np.asarray(ds.numeric(ep)[GAZE], np.float64).reshape(-1, 4)
        ok = np.isfinite(gaze).all(1)
        depth = ds.episode(ep, cameras=[ds.schema.depth_key])[ds.schema.depth_key]
        recorded = triangulate_gaze(gaze[ok], camera, world_from_left)
        group = ds.episode_meta(ep).task_group
        for hold in args.holds:
            derived = stereo_gaze_track(gaze[ok, :2], depth[ok], cal, args.side_frac, hold, FALLBACK_DEPTH)
            mm = 1000 * np.linalg.norm(triangulate_gaze(derived, camera, world_from_left) - recorded, axis=1)
            errors[hold].setdefault(group, []).extend(mm.tolist())
    for hold in args.holds:
        print(f"hold {hold:g} x fovea side" + (" (depth measured every step)" if hold == 0 else ""))
        for group, e in errors[hold].items():
            e = np.asarray(e)
            print(f"  {group:10s} frames {len(e):5d}  median {np.median(e):6.1f} mm  "
                  f"p90 {np.percentile(e, 90):6.1f} mm  over 50 mm {np.mean(e > 50):6.1%}")


if __name__ == "__main__":
    main()
