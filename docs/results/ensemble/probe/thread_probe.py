"""Where a policy's thread episode fails: the rod's and the ring's poses, every third step
(`--trace`) or at the end, beside the expert on the same seed (`--expert`).

    python thread_probe.py AGENT SEED[,SEED...] [--expert] [--trace]

AGENT as `daa eval --agent` takes it (NAME=RUN+RUN2@GAZE_RUN) or `expert`; run from the
repository root with MUJOCO_GL=egl. Output: output.txt (docs/training.md §7 row 53).
"""

import argparse
import json

import numpy as np

from daa.eval.agents import AgentSpec, parse_agent
from daa.eval.experiments import episode_specs
from daa.eval.runner import RunnerConfig, _Worker, run_episode
from daa.sim.tasks.thread import RING_HALF, RING_INNER, ROD_HALF, ROD_RADIUS


def geometry(scene) -> dict:
    """Rod against ring: tilts, the rod's axis off the ring's centre, depth through it."""
    ring, r_ring = scene.body_pose("ring")
    rod, r_rod = scene.body_pose("rod")
    n, axis = r_ring[:, 2], r_rod[:, 2]
    rel = rod - ring
    lateral = rel - np.dot(rel, n) * n
    bottom = np.dot(rod - axis * ROD_HALF - ring, n)
    return {"ring_up": round(float(n[2]), 3), "rod_up": round(float(axis[2]), 3),
            "lateral_mm": round(1000 * float(np.linalg.norm(lateral)), 1),
            "tolerance_mm": round(1000 * (RING_INNER - ROD_RADIUS), 1),
            "bottom_below_ring_mm": round(-1000 * float(bottom), 1), "needed_mm": 1000 * RING_HALF,
            "ring_above_table_mm": round(1000 * float(ring[2] - scene.table_top), 1)}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("agent")
    p.add_argument("seeds")
    p.add_argument("--expert", action="store_true", help="the expert on each seed too")
    p.add_argument("--trace", action="store_true", help="every third step, not only the end")
    args = p.parse_args()
    agent = AgentSpec("expert", "expert") if args.agent == "expert" else parse_agent(args.agent)
    agents = [agent, AgentSpec("expert", "expert")] if args.expert and agent.kind != "expert" else [agent]
    cfg = RunnerConfig(height=180, width=320, controller_kp=2500.0)  # the reference's data
    worker = _Worker(agents, cfg, "/tmp/thread-probe", 1)
    for seed in (int(s) for s in args.seeds.split(",")):
        for a in agents:
            spec = episode_specs(["thread"], 1, seed_base=seed, horizons={"thread": 147})[0]
            env = worker.env(spec)
            step, t = env.step, [0]

            def traced(action, step=step, t=t, env=env):
                out = step(action)
                if args.trace and t[0] % 3 == 0:
                    print(json.dumps({"t": t[0], **geometry(env.unwrapped.scene)}), flush=True)
                t[0] += 1
                return out

            env.step = traced
            r = run_episode(env, a, spec, worker.actors[a.name], cfg)
            env.step = step
            print(json.dumps({"agent": a.name, "seed": seed, "success": r.success, "steps": r.steps,
                              **geometry(env.unwrapped.scene)}), flush=True)


if __name__ == "__main__":
    main()
