"""Gradient norm of each weighted policy loss term on a run's own training frames.

    python scripts/loss_gradients.py RUN [--batches 8] [--batch-size 8] [--goal-min-std S]

The trainer clips each network's whole gradient to `train.grad_clip`; a term whose
gradient is far larger than the others' then sets the direction alone and the others
learn at a fraction of the set rate. This is how docs/model.md found the goal mixture's
gradient (norm 13-47 at weight 0.01) starving the local head (0.4-1.6). Prints, per
batch and term, the norm over all policy parameters and over the shared trunk
(backbone, projections, encoder). `--goal-min-std` replaces the run's floor under the goal
mixture's std (e.g. 0.000912, e^-7, the floor before `policy.goal_min_std`).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from daa.data.loader import SampleSettings, TrainingSamples
from daa.data.views import ViewStore
from daa.models.language import LanguageEmbedding
from daa.train.checkpoint import checkpoint_dir, load_models, read_trainer_state
from daa.train.modules import to_float

TRUNK = ("backbone", "vision_proj", "state_proj", "gaze_proj", "lang_proj", "encoder")


def _norm(grads) -> float:
    return float(torch.sqrt(sum((g.detach() ** 2).sum() for g in grads if g is not None)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("--batches", type=int, default=8)
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--goal-min-std", type=float, default=None)
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg, _gaze, policy, normalizer, language = load_models(args.run, "cpu")
    if args.goal_min_std is not None:
        policy.cfg.goal_min_std = args.goal_min_std
    state = read_trainer_state(checkpoint_dir(args.run))
    store = ViewStore(state["view"])
    frames = store.episode_frames(state["train_episodes"])
    n = args.batches * args.batch_size
    frames = np.random.default_rng(0).choice(frames, min(n, len(frames)), replace=False)
    samples = TrainingSamples(state["view"], frames, normalizer, SampleSettings(
        jitter=0.0, horizon=cfg.policy.horizon, chunk=cfg.policy.local_chunk,
        previous="state" if cfg.policy.velocity else "command"))
    table = language.encode(list(store.tasks))
    weights = {"goal": cfg.policy.goal_weight, "local": cfg.policy.local_weight,
               "global": cfg.policy.global_weight, "valid": cfg.policy.valid_weight}
    params = [q for q in policy.parameters() if q.requires_grad]
    trunk = [q for name, q in policy.named_parameters() if name.startswith(TRUNK)]
    policy.train()
    print("batch  " + "  ".join(f"{k:>22s}" for k in weights) + "   (all params / trunk)")
    for b in range(0, len(frames), args.batch_size):
        items = [samples[i] for i in range(b, min(b + args.batch_size, len(frames)))]
        batch = {k: torch.stack([x[k] for x in items]) for k in items[0]}
        i = batch["task_index"].long()
        lang = LanguageEmbedding(table.tokens[i], table.mask[i], table.pooled[i])
        out = policy(to_float(batch["fovea_left"]), to_float(batch["fovea_right"]), batch["state"],
                     batch["gaze"], lang, batch.get("previous"))
        losses = policy.loss(out, batch)
        cells = []
        for term, w in weights.items():
            if term not in losses or not losses[term].requires_grad:
                cells.append(f"{'-':>22s}")
                continue
            loss = w * losses[term]
            everything = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
            shared = torch.autograd.grad(loss, trunk, retain_graph=True, allow_unused=True)
            cells.append(f"{_norm(everything):10.3f} / {_norm(shared):9.3f}")
        print(f"{b // args.batch_size:5d}  " + "  ".join(cells))


if __name__ == "__main__":
    main()
