"""Step-by-step closed-loop trace of a trained run on one recorded episode, against the recording.

    python scripts/trace_episode.py RUN DATA EPISODE [--steps 45] [--recorded-gaze]
        [--clip-velocity K] [--no-ensemble] [--positions]

Resets the simulator to the recorded episode's seed and variation, drives it with the
run's policy through the dual-action controller, and prints per step: the mode chosen
and the recorded label, the gaze error (px) against the recorded gaze, how far the acting
and the other arm are from the recorded states, how far the sent target is from the
recorded command, the acting arm's rotation error against the recorded state (degrees),
and the gripper (sent / recorded command, measured / recorded state). With
`--recorded-gaze` the policy looks where the demonstrator looked (the gaze predictor is
left out), so what goes wrong is the policy predictor's. Two probes of the controller's
side: `--clip-velocity K` holds the velocity input within K local-delta stds (a runaway
fed by its own speed stops there), `--no-ensemble` acts on each chunk's first step alone
(no temporal ensembling); `--positions` also prints the acting arm's position, the
recorded one, the recorded command and the sent target (mm).
This is how docs/training.md §7 found that the policy fails on its own training seeds:
the first target 44 mm from the recorded command, the gripper closing 12 steps early.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch

from daa.data.facts import recorded_controller_kp
from daa.data.reader import DaaDataset
from daa.data.schema import STATE
from daa.eval.controller import PREVIOUS_STATE, DualActionController
from daa.eval.policies import DaaPolicy
from daa.sim import SimConfig, make


class Probed:
    """The policy with the velocity input clipped and/or the local chunk dropped."""

    def __init__(self, policy, clip_velocity: float, ensemble: bool):
        self.policy, self.ensemble = policy, ensemble
        self.limit = clip_velocity * policy.normalizer.delta_std if clip_velocity > 0 else None

    def encode(self, instruction: str):
        return self.policy.encode(instruction)

    def gaze(self, obs, lang) -> np.ndarray:
        return self.policy.gaze(obs, lang)

    def plan(self, obs, gaze, lang):
        if self.limit is not None and PREVIOUS_STATE in obs:
            v = np.clip(obs[STATE] - obs[PREVIOUS_STATE], -self.limit, self.limit)
            obs = {**obs, PREVIOUS_STATE: obs[STATE] - v}
        plan = self.policy.plan(obs, gaze, lang)
        return plan if self.ensemble else replace(plan, local_chunk=None)


class RecordedGaze:
    """A policy that looks where the recording looked (one step per `gaze` call)."""

    def __init__(self, policy, gaze: np.ndarray):
        self.policy, self.gazes, self.t = policy, np.asarray(gaze, np.float64), -1

    def encode(self, instruction: str):
        return self.policy.encode(instruction)

    def gaze(self, obs, lang) -> np.ndarray:
        self.t += 1
        return self.gazes[min(self.t, len(self.gazes) - 1), :2]

    def plan(self, obs, gaze, lang):
        return self.policy.plan(obs, gaze, lang)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle between two 6D rotations."""
    from daa.geometry import matrix_from_rot6d

    r = matrix_from_rot6d(np.asarray(a, np.float64)).T @ matrix_from_rot6d(np.asarray(b, np.float64))
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("data")
    p.add_argument("episode", type=int)
    p.add_argument("--steps", type=int, default=45)
    p.add_argument("--recorded-gaze", action="store_true", help="use the recorded gaze")
    p.add_argument("--clip-velocity", type=float, default=0.0, metavar="K",
                   help="clip the velocity input to K local-delta stds (default 0: off)")
    p.add_argument("--no-ensemble", action="store_true", help="act on each chunk's first step")
    p.add_argument("--positions", action="store_true", help="print positions too")
    args = p.parse_args()
    torch.set_num_threads(1)
    ds = DaaDataset(args.data)
    rec, meta = ds.numeric(args.episode), ds.episode_meta(args.episode)
    policy = DaaPolicy.from_run(args.run)
    if args.clip_velocity > 0 or args.no_ensemble:
        policy = Probed(policy, args.clip_velocity, not args.no_ensemble)
    h, w = ds.schema.image_height, ds.schema.image_width
    kp = recorded_controller_kp(meta) or SimConfig.controller_kp  # the arm it was recorded on
    env = make(meta.task_group, height=h, width=w, max_steps=10**6, controller_kp=kp)
    obs, _ = env.reset(seed=int(meta.seed), options={"object_set": meta.object_set,
                                                     "lighting": meta.lighting, "background": meta.background})
    u = env.unwrapped
    st, act, gz, lab = rec["observation.state"], rec["action"], rec["gaze"], rec["dual_action"]
    ctrl = DualActionController(RecordedGaze(policy, gz) if args.recorded_gaze else policy, u.calibration)
    ctrl.reset(u.instruction)
    moved = [np.abs(act[-1, o:o + 3] - st[0, o:o + 3]).sum() for o in (0, 10)]
    arm, other = (0, 10) if moved[0] >= moved[1] else (10, 0)
    print(f"{meta.task_group} seed {meta.seed}: {u.instruction!r}; acting arm offset {arm}")
    for t in range(min(len(st), args.steps)):
        info = ctrl.step(obs)
        s, target = obs[STATE], info.target
        mm = lambda x: 1000 * float(np.linalg.norm(x))  # noqa: E731
        gaze_px = float(np.hypot(*((info.gaze[:2] - gz[t, :2]) * (w, h))))
        rot = _angle_deg(s[arm + 3:arm + 9], st[t, arm + 3:arm + 9])
        print(f"t={t:2d} mode {info.mode}/{int(np.ravel(lab[t])[0])}  gaze {gaze_px:5.1f} px  "
              f"arm {mm(s[arm:arm + 3] - st[t, arm:arm + 3]):6.1f} mm  other {mm(s[other:other + 3] - st[t, other:other + 3]):6.1f} mm  "
              f"target vs command {mm(target[arm:arm + 3] - act[t, arm:arm + 3]):6.1f} mm  "
              f"rot {rot:5.1f} deg  gripper sent {target[arm + 9]:.2f}/{act[t, arm + 9]:.2f} measured {s[arm + 9]:.2f}/{st[t, arm + 9]:.2f}")
        if args.positions:
            print("      position", *(np.round(1000 * x[arm:arm + 3]).astype(int)
                                     for x in (s, st[t], act[t], target)), sep=" | ")
        obs, *_ = env.step(target)
    env.close()


if __name__ == "__main__":
    main()
