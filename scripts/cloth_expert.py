"""The scripted expert of a cloth group over a seed range, each episode's verdict with the
two quantities its success test reads: the fold error and the highest vertex above the
table (a tent).

    python scripts/cloth_expert.py t-shirt 400:450 [--height 72 --width 128]
"""

from __future__ import annotations

import argparse
import time

from daa.sim import make
from daa.sim.experts import rollout
from daa.sim.tasks import fold, tshirt

CLOTHS = {"fold": ("cloth", fold.fold_error), "t-shirt": ("shirt", tshirt.fold_error)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("task", choices=sorted(CLOTHS))
    p.add_argument("seeds", help="START:STOP, the seeds START to STOP - 1")
    p.add_argument("--height", type=int, default=72)
    p.add_argument("--width", type=int, default=128)
    args = p.parse_args()
    start, stop = map(int, args.seeds.split(":"))
    flex, fold_error = CLOTHS[args.task]
    folded = 0
    for seed in range(start, stop):
        began = time.perf_counter()
        env = make(args.task, height=args.height, width=args.width, depth=False)
        try:
            frames, success = rollout(env, seed)
            scene = env.unwrapped.scene
            vertices = scene.flex_vertices(flex)
        finally:
            env.close()
        folded += success
        print(f"seed {seed}: {'ok  ' if success else 'FAIL'} fold error {100 * fold_error(vertices):.1f} cm, "
              f"highest vertex {100 * (vertices[:, 2].max() - scene.table_top):.1f} cm, "
              f"{len(frames['action'])} steps, {time.perf_counter() - began:.0f} s", flush=True)
    print(f"{args.task}: {folded}/{stop - start} folded")


if __name__ == "__main__":
    main()
