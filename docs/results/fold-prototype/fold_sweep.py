"""Expert success of the fold prototype on seeds FIRST..LAST-1, with module constants set.

    python fold_sweep.py FIRST LAST [CONSTANT=VALUE ...]    (after `git apply fold.patch`)

Prints one line: the settings, successes, and per seed (mean fold error, near-to-far edge
error, highest vertex above the table) in cm.
"""

import sys

import daa.sim.tasks.fold as fold
import numpy as np

import daa.sim
from daa.sim.experts import rollout


def main(argv: list[str]) -> None:
    seeds = range(int(argv[0]), int(argv[1]))
    for setting in argv[2:]:
        name, value = setting.split("=")
        setattr(fold, name, type(getattr(fold, name))(value))
    env = daa.sim.make("fold", height=72, width=128, depth=False)
    near = [fold.grid_index(0, iy) for iy in range(fold.GRID)]
    far = [fold.grid_index(fold.GRID - 1, iy) for iy in range(fold.GRID)]
    successes, errors = 0, []
    for seed in seeds:
        _, success = rollout(env, seed)
        scene = env.unwrapped.scene
        v = scene.flex_vertices("cloth")
        successes += success
        edge = np.linalg.norm(v[near, :2] - v[far, :2], axis=1).mean()
        top = v[:, 2].max() - scene.table_top
        errors.append((round(fold.fold_error(v) * 100, 1), round(edge * 100, 1), round(top * 100, 1)))
    print(argv[2:], f"{successes}/{len(seeds)}", "(mean, edge, top) cm", errors, flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
