import sys, time, numpy as np, daa.sim
import daa.sim.tasks.fold as F
from daa.sim.experts import rollout
seeds = range(int(sys.argv[1]), int(sys.argv[2]))
for kv in sys.argv[3:]:
    k, v = kv.split("="); setattr(F, k, type(getattr(F, k))(v))
env = daa.sim.make("fold", height=72, width=128, depth=False)
ok = 0; errs = []
for s in seeds:
    frames, success = rollout(env, s)
    v = env.unwrapped.scene.flex_vertices("cloth"); ok += success
    edge = np.linalg.norm(v[[F.grid_index(0, iy) for iy in range(F.GRID)], :2] - v[[F.grid_index(F.GRID - 1, iy) for iy in range(F.GRID)], :2], axis=1).mean()
    errs.append((round(F.fold_error(v) * 100, 1), round(edge * 100, 1), round((v[:, 2].max() - env.unwrapped.scene.table_top) * 100, 1)))
print(sys.argv[3:], f"{ok}/{len(seeds)}", "(mean, edge, top) cm", errs, flush=True)
