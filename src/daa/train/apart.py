"""The gaze predictor and the policy trained as two processes at once, one CPU core each.

The two networks share no weights (the policy trains on the recorded gaze), so on a CPU
they train fastest apart, one core each, about twice the steps of one run training both
(docs/training.md §7), and each network gets its own number of epochs (the gaze predictor
overfits after about four, the policy still gains after twenty). The policy run links to
its gaze run, so `daa eval --agent NAME=POLICY_RUN` and `from_pretrained` load the pair.
`train_parallel` is the same for any list of trainings (an ensemble's members too), as
many at once as there are cores: a second torch thread speeds one policy training by
almost nothing on a small CPU.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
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
    finished = (Path(run) / "run.json").is_file()
    t = time.perf_counter()
    result = train(DaaConfig.from_dict(cfg), data, run, part, resume=resume, epochs=epochs,
                   max_steps=max_steps, device=device, progress=progress).to_dict()
    return result | {"wall_time_s": None if finished else round(time.perf_counter() - t, 1)}


@dataclass(frozen=True)
class Training:
    """One network of one run to train (or resume)."""

    cfg: DaaConfig
    run: Path
    part: str
    """"gaze" or "policy"."""
    epochs: int | None = None
    """None: the config's."""


def train_parallel(trainings: dict[str, Training], data: str | Path, processes: int = 2,
                   max_steps: int | None = None, device: str = "cpu", threads: int = 1,
                   progress: bool = True) -> dict[str, dict]:
    """Train every one of `trainings` (name -> Training) on `data`, `processes` at a time in
    order, each in its own process with `threads` torch threads; returns each one's
    `RunResult.to_dict()` with its `wall_time_s` (None: found finished). They must cut the same training views,
    which are built once, before any starts. One progress bar: the first policy's."""
    from daa.data.reader import DaaDataset
    from daa.data.views import build_views
    from daa.errors import ConfigError
    from daa.train.trainer import view_settings

    if not trainings:
        return {}
    if processes < 1:
        raise ConfigError(f"trainings at once must be >= 1, got {processes}")
    first = next(iter(trainings.values())).cfg
    for name, t in trainings.items():
        if view_settings(t.cfg) != view_settings(first):
            raise ConfigError(f"training {name!r} cuts other training views than the first (input "
                              "sizes, fovea side and size, margin): train it on its own")
    build_views(DaaDataset(data), view_settings(first), progress=progress, workers=first.train.num_workers)
    barred = next((n for n, t in trainings.items() if t.part == "policy"), None)
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    with ProcessPoolExecutor(min(processes, len(trainings)), mp_context=ctx) as pool:
        futures = {name: pool.submit(train_run, t.cfg.to_dict(), str(data), str(t.run), t.part, t.epochs,
                                     max_steps, device, threads, progress and name == barred)
                   for name, t in trainings.items()}
        return {name: f.result() for name, f in futures.items()}  # a failed one raises here


def train_apart(cfg: DaaConfig, data: str | Path, runs: dict[str, Path],
                epochs: dict[str, int | None], max_steps: int | None = None,
                device: str = "cpu", threads: int = 1, progress: bool = True,
                policy_cfg: DaaConfig | None = None) -> dict[str, dict]:
    """Train `runs["gaze"]` and `runs["policy"]` (run folders) from `cfg` on `data` at once,
    each in its own process with `threads` torch threads and `epochs[part]` epochs (None:
    the config's); `policy_cfg` (None: `cfg`) is the policy's where its training differs
    (its batch, `train.vision_cache`), with the same training views. A run left unfinished
    resumes exactly. The views are built once, before the two start. The policy run links
    to the gaze run (`link_gaze_run`), so it loads as one policy. Returns each run's
    `RunResult.to_dict()`; a run that fails raises its error here."""
    from daa.train.checkpoint import link_gaze_run

    cfgs = {"gaze": cfg, "policy": policy_cfg or cfg}
    trainings = {part: Training(cfgs[part], Path(runs[part]), part, epochs.get(part))
                 for part in ("policy", "gaze")}  # the policy first: its bar is the one shown
    trained = train_parallel(trainings, data, len(PARTS), max_steps, device, threads, progress)
    link_gaze_run(runs["policy"], runs["gaze"])
    return {part: trained[part] for part in PARTS}
