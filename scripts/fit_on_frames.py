"""Open-loop fit of a run on its own training (or validation) frames, in millimetres.

    python scripts/fit_on_frames.py RUN [--split train|val|all] [--frames 1500] [--shuffle-images]
                                        [--view STORE] [--groups pick place ...] [--first]
                                        [--min-episode N]

Feeds recorded frames (the fovea centred on the recorded gaze, no augmentation) through
the run's policy and prints, per task group, medians for the acting arm (the one whose
commands move farther over the horizon):
  local frames:  |predicted - recorded local delta| (loc_err), the recorded delta's size
                 (loc_mag) and the prediction's (loc_pred), the gripper error;
  global frames: the first planned step's error (g1_err) and size (g1_mag), the error of
                 the last valid step (gend), and the predicted global length's error in
                 steps (len);
  rotation:      the angle (degrees) between the predicted and the recorded gripper
                 orientation of the acting arm: the local target s + delta (loc_rot),
                 the last valid planned step (gend_rot), and how far the recording turns
                 over that plan (turn). Positions come from the gaze anchor; an object's yaw
                 only the images can give.
A model that fits its data has loc_err and g1_err well under loc_mag and g1_mag; one whose
errors equal the magnitudes predicts nothing (docs/model.md "A floor under the goal's std").
`--shuffle-images` gives every frame the fovea crops of another frame of its batch: a
policy whose errors do not grow uses no vision (docs/training.md §7, row 20).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from daa.data.loader import SampleSettings, TrainingSamples
from daa.data.views import ViewStore
from daa.geometry import matrix_from_rot6d
from daa.models.language import LanguageEmbedding
from daa.models.policy import global_length
from daa.train.checkpoint import checkpoint_dir, load_models, read_trainer_state
from daa.train.modules import to_float

COLUMNS = ("loc_err", "loc_mag", "loc_pred", "grip", "loc_rot", "g1_err", "g1_mag", "gend", "len",
           "gend_rot", "turn")


def _mm(x: np.ndarray) -> float:
    return 1000.0 * float(np.linalg.norm(x))


def _angle(a6: np.ndarray, b6: np.ndarray) -> float:
    """Degrees between the rotations of two 6D representations."""
    ra, rb = matrix_from_rot6d(np.asarray(a6, np.float64)), matrix_from_rot6d(np.asarray(b6, np.float64))
    cos = (np.trace(ra.T @ rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("--split", choices=("train", "val", "all"), default="train")
    p.add_argument("--view", default=None,
                   help="view store to read instead of the run's (e.g. a regeneration of its data)")
    p.add_argument("--groups", nargs="+", default=None, help="only these task groups")
    p.add_argument("--min-episode", type=int, default=0,
                   help="only episodes from this index on (e.g. those a resumed generation added)")
    p.add_argument("--first", action="store_true",
                   help="only each episode's first frame (at rest: no velocity to copy)")
    p.add_argument("--frames", type=int, default=1500, help="frames sampled (default 1500)")
    p.add_argument("--shuffle-images", action="store_true",
                   help="feed each frame another frame's fovea crops (does the policy look?)")
    args = p.parse_args()
    torch.set_num_threads(2)
    cfg, _gaze, policy, nrm, language = load_models(args.run, "cpu")
    state = read_trainer_state(checkpoint_dir(args.run))
    view = args.view or state["view"]
    store = ViewStore(view)
    episodes = (range(len(store.episodes)) if args.split == "all" else state[f"{args.split}_episodes"])
    episodes = [e for e in episodes if e >= args.min_episode]
    if args.groups:
        episodes = [e for e in episodes if store.episodes[e]["task_group"] in args.groups]
    frames = store.episode_frames(list(episodes))
    if args.first:
        frames = frames[store["frame"][frames] == 0]
    if len(frames) > args.frames:
        frames = np.sort(np.random.default_rng(0).choice(frames, args.frames, replace=False))
    samples = TrainingSamples(view, frames, nrm, SampleSettings(
        jitter=0.0, horizon=cfg.policy.horizon, chunk=cfg.policy.local_chunk,
        previous="state" if cfg.policy.velocity else "command"))
    table = language.encode(list(store.tasks))
    groups = [e["task_group"] for e in store.episodes]
    rows: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    with torch.no_grad():
        for a in range(0, len(frames), 32):
            items = [samples[i] for i in range(a, min(a + 32, len(frames)))]
            batch = {k: torch.stack([x[k] for x in items]) for k in items[0]}
            i = batch["task_index"].long()
            lang = LanguageEmbedding(table.tokens[i], table.mask[i], table.pooled[i])
            left, right = to_float(batch["fovea_left"]), to_float(batch["fovea_right"])
            if args.shuffle_images:
                other = torch.roll(torch.arange(len(items)), len(items) // 2)  # another episode's
                left, right = left[other], right[other]
            out = policy(left, right, batch["state"], batch["gaze"], lang, batch.get("previous"))
            s = nrm.unnormalize_state(batch["state"].numpy())
            local_p, local_t = (nrm.unnormalize_delta(x.numpy()) for x in (out.local, batch["local"]))
            mask, label = batch["global_mask"].numpy(), batch["dual_action"].numpy()
            has_global = out.global_traj is not None
            if has_global:
                traj_p, traj_t = (nrm.unnormalize_state(x.numpy()) for x in (out.global_traj, batch["global"]))
                length = global_length(out.global_valid_logits).numpy()
            for j in range(len(items)):
                group = groups[int(store["episode"][int(batch["index"][j])])]
                last = int(store["episode_end"][int(batch["index"][j])])
                end = store["action"][last]
                o = 0 if np.abs(end[:3] - s[j, :3]).sum() >= np.abs(end[10:13] - s[j, 10:13]).sum() else 10
                pos, rot = slice(o, o + 3), slice(o + 3, o + 9)
                for r in (rows[group], rows["ALL"]):
                    if label[j] == 1 or not has_global:
                        r["loc_err"].append(_mm(local_p[j, pos] - local_t[j, pos]))
                        r["loc_mag"].append(_mm(local_t[j, pos]))
                        r["loc_pred"].append(_mm(local_p[j, pos]))
                        r["grip"].append(abs(local_p[j, o + 9] - local_t[j, o + 9]))
                        r["loc_rot"].append(_angle(s[j, rot] + local_p[j, rot], s[j, rot] + local_t[j, rot]))
                    else:
                        n = int(mask[j].sum())
                        r["g1_err"].append(_mm(traj_p[j, 0, pos] - traj_t[j, 0, pos]))
                        r["g1_mag"].append(_mm(traj_t[j, 0, pos] - s[j, pos]))
                        r["gend"].append(_mm(traj_p[j, n - 1, pos] - traj_t[j, n - 1, pos]))
                        r["len"].append(abs(int(length[j]) - n))
                        r["gend_rot"].append(_angle(traj_p[j, n - 1, rot], traj_t[j, n - 1, rot]))
                        r["turn"].append(_angle(s[j, rot], traj_t[j, n - 1, rot]))
    print(f"{args.run}: {args.split} frames {len(frames)} (medians; mm, gripper fraction, steps)")
    print(f"{'group':10s} " + " ".join(f"{c:>8s}" for c in COLUMNS) + f" {'local n':>8s}")
    for group, r in sorted(rows.items()):
        cells = [np.median(r[c]) if r[c] else float("nan") for c in COLUMNS]
        print(f"{group:10s} " + " ".join(f"{v:8.1f}" if c != "grip" else f"{v:8.3f}"
                                         for c, v in zip(COLUMNS, cells, strict=True)) + f" {len(r['loc_err']):8d}")


if __name__ == "__main__":
    main()
