"""The fold expert on seeds FIRST..LAST-1, with module constants of `daa.sim.tasks.fold` set.

    MUJOCO_GL=egl python fold_probe.py FIRST LAST [CONSTANT=VALUE ...]

Prints one line per seed: (seed, success, mean fold error cm, near-to-far edge error cm,
highest vertex above the table cm, wall seconds, episode length in control steps).
`GRID` is not one of the constants (the corner indices are computed from it at import).
"""

import sys
import time

import numpy as np

import daa.sim
import daa.sim.tasks.fold as fold
from daa.sim.experts import rollout


def main(argv: list[str]) -> None:
    seeds = range(int(argv[0]), int(argv[1]))
    for setting in argv[2:]:
        name, value = setting.split("=")
        setattr(fold, name, type(getattr(fold, name))(value))
    env = daa.sim.make("fold", height=72, width=128, depth=False)
    near = [fold.grid_index(0, iy) for iy in range(fold.GRID)]
    far = [fold.grid_index(fold.GRID - 1, iy) for iy in range(fold.GRID)]
    for seed in seeds:
        start = time.time()
        frames, success = rollout(env, seed)
        scene = env.unwrapped.scene
        v = scene.flex_vertices("cloth")
        edge = np.linalg.norm(v[near, :2] - v[far, :2], axis=1).mean()
        top = v[:, 2].max() - scene.table_top
        print((seed, int(success), round(fold.fold_error(v) * 100, 1), round(edge * 100, 1), round(top * 100, 1),
               round(time.time() - start), len(frames["action"])), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
