"""Open-loop fit of a run's first global plan on recorded episodes, against the recording.

    python scripts/probe_first_plan.py RUN DATA EPISODE [EPISODE ...]

Resets the simulator to each recorded episode's seed and variation (so the first frame is
the recorded one: same scene, same state), asks the run for its first plan through the
dual-action controller, and prints for the acting arm how far each planned step and each
recorded command are from the start, the per-step distance between them, and how far the
plan's last step is from where the recording switched to local action. On training
episodes this separates a model that cannot fit its own data from one that does not
generalise: docs/training.md §7 found the first planned step 16-37 mm from the start
where every recording moves 1-2 mm.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from daa.data.facts import recorded_controller_kp
from daa.data.reader import DaaDataset
from daa.eval.controller import DualActionController
from daa.eval.policies import DaaPolicy
from daa.sim import SimConfig, make


def _mm(x) -> str:
    return " ".join(f"{1000 * float(np.linalg.norm(v)):4.0f}" for v in x)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("data")
    p.add_argument("episodes", type=int, nargs="+")
    args = p.parse_args()
    torch.set_num_threads(1)
    ds = DaaDataset(args.data)
    policy = DaaPolicy.from_run(args.run)
    h, w = ds.schema.image_height, ds.schema.image_width
    envs: dict = {}
    for ep in args.episodes:
        rec, meta = ds.numeric(ep), ds.episode_meta(ep)
        kp = recorded_controller_kp(meta) or SimConfig.controller_kp
        key = (meta.task_group, kp)
        env = envs.get(key) or envs.setdefault(key, make(meta.task_group, height=h, width=w,
                                                         max_steps=10**6, controller_kp=kp))
        obs, _ = env.reset(seed=int(meta.seed), options={
            "object_set": meta.object_set, "lighting": meta.lighting, "background": meta.background})
        u = env.unwrapped
        ctrl = DualActionController(policy, u.calibration)
        ctrl.reset(u.instruction)
        ctrl.step(obs)
        if ctrl.trajectory is None:
            print(f"episode {ep}: the first step is local; no plan to compare")
            continue
        plan = np.asarray(ctrl.trajectory)
        st, act, lab = rec["observation.state"], rec["action"], rec["dual_action"].ravel()
        moved = [np.abs(act[-1, o:o + 3] - st[0, o:o + 3]).sum() for o in (0, 10)]
        o = 0 if moved[0] >= moved[1] else 10
        switch = int(np.argmax(lab)) if lab.any() else len(lab)
        n = min(len(plan), len(act))
        start = st[0, o:o + 3]
        print(f"{meta.task_group} episode {ep} (seed {meta.seed}): plan of {len(plan)} steps, "
              f"recording switches at step {switch}")
        print(f"  recorded commands from the start (mm): {_mm(act[:max(n, switch), o:o + 3] - start)}")
        print(f"  planned steps from the start (mm):     {_mm(plan[:, o:o + 3] - start)}")
        print(f"  plan vs recording per step (mm):       {_mm(plan[:n, o:o + 3] - act[:n, o:o + 3])}")
        print(f"  plan's end vs the recorded switch point: "
              f"{_mm([plan[-1, o:o + 3] - act[max(switch - 1, 0), o:o + 3]])} mm")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
