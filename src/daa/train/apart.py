"""The gaze predictor and the policy trained as two processes at once, one CPU core each.

The two networks share no weights (the policy trains on the recorded gaze), so on a CPU
they train fastest apart: on the project's 2-core machine the policy alone makes 8.6
steps/s beside the gaze predictor's 5.3, where one run training both makes 4.3-4.9
(docs/training.md §7, rows 20-22), and each network gets its own number of epochs (the
gaze predictor overfits after about four, the policy still gains after twenty). The two
runs are evaluated together with `daa eval --run POLICY_RUN --gaze-run GAZE_RUN`.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from daa.config import DaaConfig

PARTS = ("gaze", "policy")


def train_run(cfg: dict, data: str, run: str, part: str, epochs: int | None,
               max_steps: int | None, device: str, threads: int, progress: bool) -> dict:
    """Train (or resume) one part of one run with `threads` torch threads; picklable
    arguments, so that it runs as well in a process of its own."""
    import torch

    from daa.train.trainer import train

    if threads:
        torch.set_num_threads(threads)
    resume = (Path(run) / "config.json").is_file()
    return train(DaaConfig.from_dict(cfg), data, run, part, resume=resume, epochs=epochs,
                 max_steps=max_steps, device=device, progress=progress).to_dict()


def train_apart(cfg: DaaConfig, data: str | Path, runs: dict[str, Path],
                epochs: dict[str, int | None], max_steps: int | None = None,
                device: str = "cpu", threads: int = 1, progress: bool = True,
                policy_cfg: DaaConfig | None = None) -> dict[str, dict]:
    """Train `runs["gaze"]` and `runs["policy"]` (run folders) from `cfg` on `data` at once,
    each in its own process with `threads` torch threads and `epochs[part]` epochs (None:
    the config's); `policy_cfg` (None: `cfg`) is the policy's where its training differs
    (its batch, `train.vision_cache`), with the same training views. A run left unfinished
    resumes exactly. The views are built once, before the two start. Returns each run's
    `RunResult.to_dict()`; a run that fails raises its error here."""
    from daa.data.reader import DaaDataset
    from daa.data.views import build_views
    from daa.errors import ConfigError
    from daa.train.trainer import view_settings

    cfgs = {"gaze": cfg, "policy": policy_cfg or cfg}
    if view_settings(cfgs["policy"]) != view_settings(cfg):
        raise ConfigError("the policy's config must cut the same training views as the gaze "
                          "predictor's (input sizes, fovea side and size, margin)")
    build_views(DaaDataset(data), view_settings(cfg), progress=progress, workers=cfg.train.num_workers)
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    with ProcessPoolExecutor(len(PARTS), mp_context=ctx) as pool:
        futures = {part: pool.submit(train_run, cfgs[part].to_dict(), str(data), str(runs[part]), part,
                                     epochs.get(part), max_steps, device, threads,
                                     progress and part == "policy")  # one bar: the policy's
                   for part in PARTS}
        return {part: f.result() for part, f in futures.items()}
