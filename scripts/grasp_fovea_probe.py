"""Is each grasp looked at? For every demonstration of a dataset, at the frame where an
arm's gripper command first closes, whether that arm's end effector lies inside the fovea
around the recorded gaze (the only image a foveated policy sees).

    python scripts/grasp_fovea_probe.py DATASET
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from daa.data.reader import DaaDataset
from daa.data.schema import ACTION, ARM_OFFSET, ARMS, GAZE, GRIPPER, STATE
from daa.fovea import SIDE_FRAC, end_effector_xy, inside_fovea


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    args = p.parse_args()
    ds = DaaDataset(args.dataset)
    cal = ds.calibration
    aspect = cal.left.width / cal.left.height
    counts: dict[tuple[str, str], list[int]] = collections.defaultdict(lambda: [0, 0])
    for ep in range(ds.num_episodes):
        group, frames = ds.episode_meta(ep).task_group, ds.numeric(ep)
        for arm in ARMS:
            closing = np.flatnonzero(frames[ACTION][:, ARM_OFFSET[arm] + GRIPPER] < 0.5)
            if not len(closing):
                continue
            t = closing[0]
            xy, _ = end_effector_xy(frames[STATE][t], cal, arms=(arm,))
            seen = inside_fovea(xy, frames[GAZE][t, :2].reshape(1, 2), SIDE_FRAC, aspect)[0]
            counts[(group, arm)][0] += bool(seen)
            counts[(group, arm)][1] += 1
    for (group, arm), (seen, n) in sorted(counts.items()):
        print(f"{group:10s} {arm:5s} {seen}/{n} grasps inside the fovea when the gripper closes")


if __name__ == "__main__":
    main()
