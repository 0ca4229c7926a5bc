"""Does a policy read an object's yaw from its images? The wrist yaw it plans at episodes' first frames.

    python scripts/yaw_probe.py RUN STORE [--min-episode N] [--groups pick place ...]

At each selected episode's first frame (the arm at rest, the fovea on the recorded gaze)
this compares the acting arm's wrist yaw in the policy's goal (the mixture's most likely
component) and at the last valid step of its first plan with the recording's, as turns from the start yaw (modulo pi: a
parallel gripper closes alike both ways). It prints per group the correlation between
planned and recorded turns, the median error and both spreads, with the policy's own
fovea crops and with another episode's (`shuffled`): the share of plans within 15 deg
of the recording (modulo pi) and the error's median and mean; a policy that reads the
yaw from its images does better with its own crops than with shuffled ones. With
`policy.vision_goal_weight`, the vision-only head's goal yaw is compared the same way.
Use STORE (a view store, e.g. under ~/.cache/daa/views/) and `--min-episode` to pick
episodes the run never trained on, such as those a resumed `daa generate` appended.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from daa.data.loader import SampleSettings, TrainingSamples
from daa.data.views import ViewStore
from daa.geometry import matrix_from_rot6d
from daa.models.language import LanguageEmbedding
from daa.train.checkpoint import load_models
from daa.train.modules import to_float


def yaw_deg(r6: np.ndarray) -> float:
    R = matrix_from_rot6d(np.asarray(r6, np.float64))
    return float(np.degrees(np.arctan2(R[1, 0], R[0, 0])))


def turn(a: float, start: float) -> float:
    """a - start in (-90, 90]: the same grasp either way round."""
    return (a - start + 90.0) % 180.0 - 90.0


def gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between two wrist yaws modulo pi, in [0, 90]."""
    d = np.abs(a - b) % 180.0
    return np.minimum(d, 180.0 - d)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("store")
    p.add_argument("--min-episode", type=int, default=0)
    p.add_argument("--groups", nargs="+", default=["pick", "place", "grasp"])
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg, _gaze, policy, nrm, language = load_models(args.run, "cpu")
    store = ViewStore(args.store)
    eps = [e for e, ep in enumerate(store.episodes) if e >= args.min_episode and ep["task_group"] in args.groups]
    frames = store.episode_frames(eps)
    frames = frames[store["frame"][frames] == 0]
    samples = TrainingSamples(args.store, frames, nrm, SampleSettings(
        jitter=0.0, horizon=cfg.policy.horizon, chunk=cfg.policy.local_chunk,
        previous="state" if cfg.policy.velocity else "command"))
    table = language.encode(list(store.tasks))
    items = [samples[i] for i in range(len(frames))]
    batch = {k: torch.stack([x[k] for x in items]) for k in items[0]}
    i = batch["task_index"].long()
    lang = LanguageEmbedding(table.tokens[i], table.mask[i], table.pooled[i])
    for shuffle in (False, True):
        left, right = to_float(batch["fovea_left"]), to_float(batch["fovea_right"])
        if shuffle:  # another episode's crops (half the batch away)
            other = torch.roll(torch.arange(len(items)), len(items) // 2)
            left, right = left[other], right[other]
        with torch.no_grad():
            out = policy(left, right, batch["state"], batch["gaze"], lang, batch.get("previous"))
        s = nrm.unnormalize_state(batch["state"].numpy())
        planned = nrm.unnormalize_state(out.global_traj.numpy())
        recorded = nrm.unnormalize_state(batch["global"].numpy())
        goals = nrm.unnormalize_state(batch["goal"].numpy())
        best = out.goal.logits.argmax(-1)  # the goal mixture's most likely component
        goal_pred = nrm.unnormalize_state(out.goal.mean[torch.arange(len(items)), best].numpy())
        n_valid = batch["global_mask"].numpy().sum(1)
        rows = []  # group, recorded turn, planned turn, goal turn, vision-goal turn, predicted goal turn
        for j in range(len(items)):
            idx = int(batch["index"][j])
            end = store["action"][int(store["episode_end"][idx])]
            o = 0 if np.abs(end[:3] - s[j, :3]).sum() >= np.abs(end[10:13] - s[j, 10:13]).sum() else 10
            rot, n = slice(o + 3, o + 9), int(n_valid[j])
            y0 = yaw_deg(s[j, rot])
            vg = np.nan
            if out.vision_goal is not None:
                k = 0 if o == 0 else 6
                r6 = out.vision_goal[j, k:k + 6].numpy() * nrm.state_std[rot] + nrm.state_mean[rot]
                vg = turn(yaw_deg(r6), y0)
            rows.append((store.episodes[int(store["episode"][idx])]["task_group"],
                         turn(yaw_deg(recorded[j, n - 1, rot]), y0), turn(yaw_deg(planned[j, n - 1, rot]), y0),
                         turn(yaw_deg(goals[j, rot]), y0), vg, turn(yaw_deg(goal_pred[j, rot]), y0)))
        name = "shuffled" if shuffle else "own"
        for g in args.groups:
            r = np.array([x[1:] for x in rows if x[0] == g], np.float64)
            if len(r) < 3:
                continue
            err, gerr = gap(r[:, 0], r[:, 1]), gap(r[:, 2], r[:, 4])
            line = (f"{name:8s} {g:10s} n={len(r):3d}  goal: within 15 deg {np.mean(gerr <= 15):4.0%}, "
                    f"err med {np.median(gerr):5.1f} (turn med {np.median(np.abs(r[:, 2])):5.1f}) | "
                    f"plan end: within 15 deg {np.mean(err <= 15):4.0%}, err med {np.median(err):5.1f} "
                    f"(turn med {np.median(np.abs(r[:, 0])):5.1f})")
            if not np.isnan(r[:, 3]).any():
                verr = gap(r[:, 2], r[:, 3])
                line += f" | vision goal: within 15 deg {np.mean(verr <= 15):4.0%}, err med {np.median(verr):5.1f}"
            print(line)


if __name__ == "__main__":
    main()
