"""Where does a gaze predictor fail within an episode? Its error by dual-action phase.

    python scripts/gaze_phase_probe.py RUN STORE [--min-episode N] [--groups place thread ...]

Runs the gaze predictor of RUN (a training run or an exported policy folder) on every
frame of the selected episodes of a view store (e.g. under ~/.cache/daa/views/; use
`--min-episode` to keep to episodes the run never trained on) and compares its left gaze
with the recorded one. Frames are grouped by phase: the k-th run of equal dual-action
labels (phase 0 = the first reach, 1 = the first local interaction, 2 = the carry after
it, ...). Per group and phase it prints the frames, the median error in pixels of the
320-px-wide image and the share within a quarter of the fovea side (where the
controller's fixation hold keeps the old gaze) and within the fovea's half side (where
the target is at least inside the fovea).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from daa.data.views import ViewStore
from daa.models.language import LanguageEmbedding
from daa.train.checkpoint import load_models
from daa.train.modules import to_float


def phases(labels: np.ndarray) -> np.ndarray:
    """Index of the run of equal labels each frame belongs to (0, 0, 1, 1, 1, 2, ...)."""
    change = np.concatenate([[0], (np.diff(labels) != 0).astype(int)])
    return np.cumsum(change)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("store")
    p.add_argument("--min-episode", type=int, default=0)
    p.add_argument("--groups", nargs="+", default=["place", "thread", "pick", "grasp"])
    p.add_argument("--batch", type=int, default=64)
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg, gaze, _policy, nrm, language = load_models(args.run, "cpu")
    store = ViewStore(args.store)
    side = store.settings.fovea.side_frac  # fovea side as a fraction of the image width
    width, height = store.info["image_width"], store.info["image_height"]
    table = language.encode(list(store.tasks))
    errors: dict[tuple[str, int], list[float]] = defaultdict(list)
    for e, ep in enumerate(store.episodes):
        if e < args.min_episode or ep["task_group"] not in args.groups:
            continue
        frames = store.episode_frames([e])
        phase = phases(store["dual_action"][frames].astype(int))
        recorded = store["gaze"][frames, :2]
        predicted = []
        for s in range(0, len(frames), args.batch):
            idx = frames[s:s + args.batch]
            image = to_float(torch.from_numpy(np.ascontiguousarray(store["global"][idx])).permute(0, 3, 1, 2))
            t = torch.full((len(idx),), store.task_index_of(int(idx[0])), dtype=torch.long)
            lang = LanguageEmbedding(table.tokens[t], table.mask[t], table.pooled[t])
            state = torch.from_numpy(nrm.normalize_state(store["state"][idx]).astype(np.float32))
            predicted.append(gaze.predict(image, lang, state=state)[1].numpy())
        d = (np.concatenate(predicted) - recorded) * np.array([width, height])
        err = np.hypot(d[:, 0], d[:, 1])
        for k, x in zip(phase, err, strict=True):
            if np.isfinite(x):
                errors[(ep["task_group"], int(min(k, 4)))].append(float(x))
    fovea_px = side * width
    print(f"fovea side {fovea_px:.0f} px; hold radius {fovea_px / 4:.0f} px")
    for (g, k), xs in sorted(errors.items()):
        x = np.array(xs)
        print(f"{g:10s} phase {k}{'+' if k == 4 else ' '} frames {len(x):5d}  median {np.median(x):5.1f} px  "
              f"within hold {np.mean(x <= fovea_px / 4):4.0%}  within fovea {np.mean(x <= fovea_px / 2):4.0%}")


if __name__ == "__main__":
    main()
