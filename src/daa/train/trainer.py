"""The training run: views -> samples -> AdamW with warm-up + cosine -> checkpoints.

`train(cfg, data_root, out_dir, part)` trains the gaze predictor, the policy or both
(`part` = gaze | policy | all) and returns a `RunResult`. One process, or one of several
launched by `torchrun` (DDP, or FSDP2 with `train.distributed = "fsdp"`): the global
batch is `train.batch_size` x processes, each process runs `train.grad_accum`
micro-batches per step. Exactness: every random choice is seeded by (seed, step,
micro-batch) or (seed, epoch, frame), so an interrupted run resumed from its checkpoint
logs the same losses as one never interrupted, and 2 processes the same as 1 process
accumulating 2 micro-batches (on CPU; GPU kernels are not bit-deterministic).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from daa.config import DaaConfig
from daa.data.facts import training_facts
from daa.data.loader import (
    SampleSettings,
    StepBatches,
    TrainingSamples,
    eval_batches,
    make_loader,
    select_episodes,
    split_episodes,
)
from daa.data.normalize import Normalizer
from daa.data.targets import global_offset_std, local_chunk
from daa.data.views import ViewSettings, ViewStore, build_views, view_dir, view_key
from daa.errors import ConfigError, TrainingError, UnknownNameError
from daa.models.language import build_language_encoder
from daa.train import distributed as dist_
from daa.train.checkpoint import (
    check_resumable,
    checkpoint_dir,
    init_from_run,
    load_checkpoint,
    load_config,
    read_trainer_state,
    save_checkpoint,
)
from daa.train.features import check_cacheable, frozen_maps
from daa.train.metrics import RunLog, plot_curves
from daa.train.modules import PART_CHOICES, TrainModule
from daa.train.steps import NonFiniteLoss, Optimization

FORMAT = 1
CURVES_EVERY_S = 120.0
"""Seconds between redrawings of a running training's `curves.png` at epoch ends (each
reads the whole log: 2 s a time in a run of short epochs); it is drawn again at the end."""


@dataclass
class RunResult:
    """What a finished (or stopped) run reports; also written to `<run>/run.json`."""

    run_dir: Path
    """The run folder (config, normaliser, checkpoint, metrics, plot, TensorBoard)."""
    parts: tuple[str, ...]
    """The trained networks: ("gaze",), ("policy",) or both."""
    steps: int
    """Optimiser steps done in total (including those before a resume)."""
    epochs: float
    """Epochs done (fractional when stopped by max_steps)."""
    train_loss: dict[str, float]
    """Losses of the last step."""
    val_loss: dict[str, float] | None
    """Losses of the last validation (None without a validation split)."""
    samples_per_s: float
    """Mean training throughput of the invocation that trained (all processes together; a
    resume of a finished run reports, and keeps, the `run.json` it finds)."""
    stopped: str
    """`done` (all epochs), `max_steps`."""
    data: dict | None = None
    """The facts of the dataset it learned from (`daa.data.facts.TrainingFacts.to_dict`):
    evaluation renders at its image size, with its arm stiffness, off its seeds."""

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["run_dir"] = str(self.run_dir)
        d["parts"] = list(self.parts)
        return d


def view_settings(cfg: DaaConfig) -> ViewSettings:
    """The training-view store a configuration needs."""
    return ViewSettings(
        global_height=cfg.gaze.image_height, global_width=cfg.gaze.image_width,
        fovea=cfg.fovea, margin=cfg.data.view_margin, whole=cfg.policy.vision == "global",
    )


def _step_seed(seed: int, step: int, micro: int) -> int:
    """Seed of dropout & co. for one micro-batch: equal for a sample whichever process runs it."""
    return int(np.random.SeedSequence([seed, step, micro]).generate_state(1)[0])


def _autocast(cfg: DaaConfig, device: torch.device):
    """(autocast context factory, grad scaler or None) for the config and device."""
    if not cfg.train.amp or device.type != "cuda":
        return contextlib.nullcontext, None
    if torch.cuda.is_bf16_supported():
        return (lambda: torch.autocast("cuda", dtype=torch.bfloat16)), None
    scaler = torch.amp.GradScaler("cuda")
    return (lambda: torch.autocast("cuda", dtype=torch.float16)), scaler


def _param_groups(module: TrainModule, cfg: DaaConfig) -> list[dict]:
    """One group per (part, decayed or not): weight decay on matrices only, as nanoGPT."""
    groups = []
    for part in module.parts:
        named = [(n, p) for n, p in getattr(module, part).named_parameters() if p.requires_grad]
        decay = [p for _, p in named if p.dim() >= 2]
        flat = [p for _, p in named if p.dim() < 2]
        groups.append({"params": decay, "weight_decay": cfg.train.weight_decay, "part": part})
        groups.append({"params": flat, "weight_decay": 0.0, "part": part})
    return [g for g in groups if g["params"]]


def _to(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _prepare_run(cfg: DaaConfig, out: Path, resume: bool) -> tuple[DaaConfig, Path | None]:
    ckpt = checkpoint_dir(out)
    if resume:
        if ckpt is None:
            raise TrainingError(f"{out}: nothing to resume (no checkpoint)")
        saved = load_config(out)
        check_resumable(ckpt)  # damaged JSON is named before the dataset is opened
        saved.train.epochs = cfg.train.epochs  # the one setting a resume may extend
        return saved, ckpt
    if ckpt is not None:
        raise TrainingError(f"{out}: holds a checkpoint already; pass --resume or another --out")
    return cfg, None


def train(
    cfg: DaaConfig,
    data_root: str | Path,
    out_dir: str | Path,
    part: str = "all",
    *,
    tasks: list[str] | None = None,
    task_groups: list[str] | None = None,
    resume: bool = False,
    epochs: int | None = None,
    max_steps: int | None = None,
    device: str | None = None,
    views_dir: str | Path | None = None,
    num_workers: int | None = None,
    progress: bool = True,
    tensorboard: bool = True,
) -> RunResult:
    """Train `part` (gaze | policy | all) of `cfg` on the dataset at `data_root` into `out_dir`.

    `tasks` / `task_groups` override cfg.data's filters, `epochs` cfg.train.epochs (also
    on resume, to extend a run); `max_steps` stops early (after a checkpoint) without
    changing the schedule, which always spans the configured epochs.
    """
    from daa.data.reader import DaaDataset

    if part not in PART_CHOICES:
        raise UnknownNameError("training part", part, list(PART_CHOICES))
    parts = PART_CHOICES[part]
    cfg = DaaConfig.from_dict(cfg.to_dict())  # a private copy
    if epochs is not None:
        if epochs <= 0:
            raise ConfigError(f"epochs must be positive, got {epochs}")
        cfg.train.epochs = epochs
    if tasks is not None:
        cfg.data.tasks = tuple(tasks)
    if task_groups is not None:
        cfg.data.task_groups = tuple(task_groups)
    if num_workers is not None and num_workers < 0:
        raise ConfigError(f"num_workers must be >= 0, got {num_workers}")
    out = Path(out_dir)
    cfg, ckpt = _prepare_run(cfg, out, resume)
    env = dist_.init(device)
    try:
        return _train(cfg, DaaDataset(data_root), out, parts, ckpt, env, max_steps, views_dir,
                      num_workers, progress, tensorboard)
    finally:
        dist_.shutdown(env)


@dataclass
class TrainState:
    """Everything a run holds from its set-up to its end: what it trains on, the networks,
    the optimiser and where it stands (`step`, the last validation). `set_up` builds it
    (fresh, or from the checkpoint it resumes); the steps below advance it."""

    cfg: DaaConfig
    """The run's configuration (a resumed run's own)."""
    env: dist_.DistEnv
    """Process, device and world of this process."""
    out: Path
    """The run folder."""
    parts: tuple[str, ...]
    """The trained networks."""
    store_path: Path
    """The training-view store."""
    view_key: str
    """The store's key, checked on resume: the data must not change under a run."""
    train_episodes: list[int]
    """Episodes of the training split."""
    val_episodes: list[int]
    """Episodes of the validation split."""
    samples: TrainingSamples
    """Training samples (augmented)."""
    val_samples: TrainingSamples
    """Validation samples (no jitter)."""
    module: TrainModule
    """The networks and their losses."""
    wrapped: torch.nn.Module
    """`module` as this process runs it (itself, DDP or FSDP)."""
    optimization: Optimization
    """AdamW, its schedule and clipping."""
    autocast: Callable
    """Context factory of the run's precision."""
    log: RunLog
    """metrics.jsonl (and TensorBoard)."""
    steps_per_epoch: int
    """Optimiser steps per pass over the training split."""
    step: int = 0
    """Optimiser steps done (including those before a resume)."""
    start_epoch: int = 0
    """Epoch the run (re)starts in."""
    start_in_epoch: int = 0
    """Step within `start_epoch` it restarts at."""
    last_val: dict[str, float] | None = None
    """Losses of the last validation."""
    plotted: float = field(default_factory=time.perf_counter)
    """When `curves.png` was last drawn (`time.perf_counter`)."""

    @property
    def global_batch(self) -> int:
        """Samples per optimiser step, all processes together."""
        return self.cfg.train.batch_size * self.env.world

    @property
    def total_steps(self) -> int:
        return self.optimization.total_steps

    def trainer_state(self, epoch: int, in_epoch: int) -> dict:
        """The JSON that, with the weights, lets a resumed run continue exactly."""
        tc, scaler = self.cfg.train, self.optimization.scaler
        return {
            "format": FORMAT, "step": self.step, "epoch": epoch, "step_in_epoch": in_epoch,
            "steps_per_epoch": self.steps_per_epoch, "total_steps": self.total_steps,
            "global_batch": self.global_batch, "world": self.env.world,
            "grad_accum": tc.grad_accum, "parts": list(self.parts),
            "data_order": {"sampler": "StepBatches", "seed": tc.seed, "epoch": epoch,
                           "start_step": in_epoch},
            "train_episodes": list(self.train_episodes), "val_episodes": list(self.val_episodes),
            "view": str(self.store_path), "view_key": self.view_key,
            "scaler": scaler.state_dict() if scaler else None, "last_val": self.last_val,
        }

    def save(self, epoch: int, in_epoch: int) -> Path:
        """Checkpoint at step `in_epoch` of `epoch` (the next step to run)."""
        return save_checkpoint(self.out, self.wrapped, self.optimization.optimizer,
                               self.trainer_state(epoch, in_epoch), self.env.main)


def fit_normalizer(store: ViewStore, frames: np.ndarray, chunk: int) -> Normalizer:
    """Statistics of the training split's states and local actions (and chunks of them)."""
    s = store["state"][frames]
    chunks = None if chunk == 1 else local_chunk(store["state"], store["action"], chunk, frames,
                                                 store["episode_end"][frames])
    return Normalizer.from_arrays(s, store["action"][frames] - s, chunks=chunks)


def _source_normalizer(source: str, cfg: DaaConfig, parts: tuple[str, ...]) -> Normalizer:
    """A fine-tuned run keeps the statistics of the run it starts from: its weights were
    learnt in those units, and new statistics would move every input and target under them
    (a gaze run that reads the states would then no longer fit the policy either)."""
    normalizer = Normalizer.load(source)
    if "policy" in parts and normalizer.chunk != cfg.policy.local_chunk:
        raise ConfigError(f"{source}: its normaliser covers {normalizer.chunk} local steps, the "
                          f"config {cfg.policy.local_chunk} (policy.local_chunk; train.init_from)")
    return normalizer


def set_up(cfg: DaaConfig, ds, out: Path, parts: tuple[str, ...], ckpt: Path | None, env,
           views_dir, workers: int, tensorboard: bool, progress: bool) -> TrainState:
    """Views, splits, normaliser, networks, optimiser: a fresh run's, or the checkpoint's."""
    tc = cfg.train
    settings = view_settings(cfg)
    if env.main:
        out.mkdir(parents=True, exist_ok=True)
        build_views(ds, settings, views_dir, progress=progress, workers=workers)
    dist_.barrier(env)
    store_path = view_dir(ds.root, settings, views_dir)
    store = ViewStore(store_path)
    key = view_key(ds.root, settings)

    # Which frames.
    state = read_trainer_state(ckpt) if ckpt else None
    if state and state.get("view_key") != key:
        raise TrainingError(f"{ds.root}: the dataset (or its view settings) changed since the "
                            f"checkpoint in {ckpt}; cannot resume exactly")
    if state:
        train_eps, val_eps = state["train_episodes"], state["val_episodes"]
    else:
        chosen = select_episodes(store, cfg.data.tasks, cfg.data.task_groups)
        train_eps, val_eps = split_episodes(chosen, tc.val_frac, tc.seed)
    train_frames, val_frames = store.episode_frames(train_eps), store.episode_frames(val_eps)
    global_batch = tc.batch_size * env.world
    if len(train_frames) < global_batch:
        raise TrainingError(f"{ds.root}: the training split has {len(train_frames)} frames, "
                            f"fewer than one batch of {global_batch}")
    if tc.batch_size % tc.grad_accum:
        raise ConfigError(f"train.batch_size ({tc.batch_size}) must be a multiple of "
                          f"train.grad_accum ({tc.grad_accum})")
    if "gaze" in parts and not np.isfinite(store["gaze"][train_frames, :2]).all(1).any():
        raise TrainingError(f"{ds.root}: no valid left gaze in the training split; cannot train gaze")

    if ckpt:
        normalizer = Normalizer.load(out)
    else:
        normalizer = (_source_normalizer(tc.init_from, cfg, parts) if tc.init_from
                      else fit_normalizer(store, train_frames, cfg.policy.local_chunk))
        if env.main:
            normalizer.save(out)
            cfg.to_json(out / "config.json")

    # Models.
    language = build_language_encoder(cfg.language)
    table = language.encode(list(store.tasks))  # once per distinct task, by task index
    torch.manual_seed(tc.seed)
    gaze, policy = build_models_weights(cfg, parts)
    if tc.init_from and not ckpt:  # fine-tuning; a resume restores its own weights below
        init_from_run(tc.init_from, {"gaze": gaze, "policy": policy})
    step_std = None
    if policy is not None and cfg.policy.global_step_norm and cfg.policy.dual_action:
        step_std = global_offset_std(store["state"], store["action"], train_frames, store["last_global"],
                                     store["dual_action"], cfg.policy.horizon)
    module = TrainModule(gaze, policy, table, normalizer, ds.calibration, step_std,
                         fovea_side=cfg.fovea.side_frac).to(env.device)
    grid = (cfg.gaze.grid_rows, cfg.gaze.grid_cols)
    previous = "state" if cfg.policy.velocity else "command"
    images = sample_images(parts, tc.vision_cache)
    centred = SampleSettings(jitter=0.0, horizon=cfg.policy.horizon, seed=tc.seed, chunk=cfg.policy.local_chunk,
                             whole=cfg.policy.vision == "global", previous=previous, images=images)
    if policy is not None and tc.vision_cache:
        check_cacheable(cfg)
        every = TrainingSamples(store_path, np.union1d(train_frames, val_frames), normalizer,
                                replace(centred, images=("fovea",)), grid)
        module.set_vision_maps(*frozen_maps(policy, every, module.lang_pooled, env.device,
                                            workers=workers, progress=progress and env.main))
    wrapped = dist_.wrap(module, env, tc.distributed)
    # One fused kernel for every parameter (5x faster than a loop over them on the CPU);
    # FSDP's sharded parameters take the plain loop.
    optimizer = torch.optim.AdamW(_param_groups(module, cfg), lr=tc.lr_min, betas=(0.9, 0.999),
                                  fused=tc.distributed != "fsdp" or env.world == 1)
    autocast, scaler = _autocast(cfg, env.device)
    per_epoch = StepBatches.steps_per_epoch(len(train_frames), global_batch)
    optimization = Optimization(optimizer, [getattr(module, p) for p in module.parts], tc,
                                per_epoch * tc.epochs, scaler)

    step, start_epoch, start_in_epoch = 0, 0, 0
    log = RunLog(out, enabled=env.main, tensorboard=tensorboard)
    if ckpt:
        state = load_checkpoint(ckpt, wrapped, optimizer)
        if state["global_batch"] != global_batch:
            raise TrainingError(f"{ckpt}: saved with a global batch of {state['global_batch']}, "
                                f"now {global_batch} (batch_size x processes); cannot resume exactly")
        step, start_epoch, start_in_epoch = state["step"], state["epoch"], state["step_in_epoch"]
        if scaler is not None and state.get("scaler"):
            scaler.load_state_dict(state["scaler"])
    # Records past the checkpoint (or, in a fresh run, those of an earlier run killed before
    # its first checkpoint) go, and with them a line half-written by a kill.
    log.truncate_after(step)

    samples = TrainingSamples(store_path, train_frames, normalizer, SampleSettings(
        jitter=cfg.data.fovea_jitter, color=cfg.data.color_jitter,
        lighting=cfg.data.lighting_jitter, horizon=cfg.policy.horizon, seed=tc.seed,
        chunk=cfg.policy.local_chunk, whole=cfg.policy.vision == "global", gaze_shift=cfg.data.gaze_shift,
        previous=previous, previous_noise=cfg.data.previous_noise, images=images), grid)
    val_samples = TrainingSamples(store_path, val_frames, normalizer, centred, grid)
    return TrainState(
        cfg, env, out, parts, store_path, key, list(train_eps), list(val_eps), samples,
        val_samples, module, wrapped, optimization, autocast, log, per_epoch, step,
        start_epoch, start_in_epoch, state.get("last_val") if state else None,
    )


def sample_images(parts: tuple[str, ...], vision_cache: bool) -> tuple[str, ...]:
    """The images the networks being trained read: the gaze predictor its global view, the
    policy its fovea crops (none on cached vision maps)."""
    return (*(("global",) if "gaze" in parts else ()),
            *(("fovea",) if "policy" in parts and not vision_cache else ()))


def _accumulate(ts: TrainState, loader) -> dict[str, float]:
    """Forward and backward passes of this process's micro-batches of one step; the
    step's losses, averaged over micro-batches and processes."""
    tc, env = ts.cfg.train, ts.env
    sums: dict[str, torch.Tensor] = {}
    for a in range(tc.grad_accum):
        batch = _to(next(loader), env.device)
        torch.manual_seed(_step_seed(tc.seed, ts.step, env.rank * tc.grad_accum + a))
        sync = a == tc.grad_accum - 1 or not hasattr(ts.wrapped, "no_sync")
        with (contextlib.nullcontext() if sync else ts.wrapped.no_sync()), ts.autocast():
            losses = ts.wrapped(batch)
        ts.optimization.backward(losses["total"] / tc.grad_accum)
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + v.detach().float() / tc.grad_accum
    names = sorted(sums)
    vec = dist_.mean_over_processes(env, torch.stack([sums[k] for k in names]))
    return {k: float(v) for k, v in zip(names, vec.tolist(), strict=True)}


def train_step(ts: TrainState, loader, epoch: int) -> tuple[dict[str, float], float]:
    """One optimiser step on the next micro-batches of `loader`: (losses, learning rate).
    A non-finite loss stops the run, naming the last good checkpoint."""
    ts.wrapped.train()
    try:
        losses, lr = ts.optimization.step(ts.step, partial(_accumulate, ts, loader))
    except NonFiniteLoss as e:
        good = checkpoint_dir(ts.out)
        bad = ", ".join(f"{k}={v}" for k, v in e.losses.items() if not math.isfinite(v))
        raise TrainingError(
            f"non-finite loss at step {ts.step} (epoch {epoch}): {bad}; stopped, last good "
            f"checkpoint: {good if good else 'none (failed before the first)'}") from e
    ts.step += 1
    return losses, lr


def end_of_epoch(ts: TrainState, epoch: int, workers: int) -> None:
    """Validation, its log record, the epoch's checkpoint and the curves."""
    tc = ts.cfg.train
    ts.last_val = validate(ts.wrapped, ts.module, ts.val_samples, ts.env,
                           tc.batch_size // tc.grad_accum, tc, ts.autocast, workers)
    if ts.last_val is not None:
        ts.log.write({"kind": "val", "step": ts.step, "epoch": epoch, "loss": ts.last_val})
    ts.save(epoch + 1, 0)
    if ts.env.main and time.perf_counter() - ts.plotted > CURVES_EVERY_S:  # (and when the run ends)
        plot_curves(ts.out)
        ts.plotted = time.perf_counter()


def _train(cfg, ds, out, parts, ckpt, env, max_steps, views_dir, num_workers, progress, tensorboard):
    tc = cfg.train
    workers = tc.num_workers if num_workers is None else num_workers
    ts = set_up(cfg, ds, out, parts, ckpt, env, views_dir, workers, tensorboard, progress)
    per_epoch, total, global_batch = ts.steps_per_epoch, ts.total_steps, ts.global_batch
    end = total if max_steps is None else min(total, max_steps)
    bar = tqdm(total=end, initial=min(ts.step, end), desc=f"train {'+'.join(parts)}", unit="step",
               disable=not (progress and env.main), dynamic_ncols=True)
    last_loss: dict[str, float] = {}
    stopped = "done"
    t_start, n_samples, rate = time.perf_counter(), 0, 0.0
    try:
        for epoch in range(ts.start_epoch, tc.epochs):
            if ts.step >= end:
                break
            first = ts.start_in_epoch if epoch == ts.start_epoch else 0
            batches = StepBatches(len(ts.samples), global_batch, epoch, tc.seed, env.rank,
                                  env.world, tc.grad_accum, start_step=first)
            loader = iter(make_loader(ts.samples, batches, workers))
            in_epoch = first
            while in_epoch < per_epoch and ts.step < end:
                t0 = time.perf_counter()
                last_loss, lr = train_step(ts, loader, epoch)
                in_epoch += 1
                dt = time.perf_counter() - t0
                n_samples += global_batch
                rate = global_batch / dt if rate == 0 else 0.9 * rate + 0.1 * global_batch / dt
                ts.log.write({"kind": "train", "step": ts.step, "epoch": epoch, "lr": lr,
                              "samples_per_s": global_batch / dt, "loss": last_loss})
                bar.set_postfix(loss=f"{last_loss['total']:.4g}", lr=f"{lr:.2e}", sps=f"{rate:.1f}", refresh=False)
                bar.update(1)
                if tc.checkpoint_every and ts.step % tc.checkpoint_every == 0 and in_epoch < per_epoch:
                    ts.save(epoch, in_epoch)
            if in_epoch < per_epoch:  # stopped by max_steps inside the epoch
                stopped = "max_steps"
                ts.save(epoch, in_epoch)
                break
            end_of_epoch(ts, epoch, workers)
        if stopped == "done" and ts.step >= end and end < total:
            stopped = "max_steps"
    finally:
        bar.close()
        ts.log.close()
    if n_samples == 0 and (done := recorded_result(out, ts.step)) is not None:
        return done  # nothing trained now: the run.json of the training stays as it was
    elapsed = time.perf_counter() - t_start
    result = RunResult(
        run_dir=out, parts=parts, steps=ts.step, epochs=ts.step / per_epoch, train_loss=last_loss,
        val_loss=ts.last_val, samples_per_s=n_samples / elapsed if n_samples else 0.0, stopped=stopped,
        data=training_facts(ds.root).to_dict(),
    )
    if env.main:
        plot_curves(out)
        (out / "run.json").write_text(json.dumps(result.to_dict(), indent=1) + "\n")
    return result


def recorded_result(run_dir: Path, steps: int) -> RunResult | None:
    """The run's `run.json` when it records `steps` steps (a finished run found again),
    else None."""
    path = run_dir / "run.json"
    try:
        doc = json.loads(path.read_text())
        if doc.get("steps") != steps:
            return None
        return RunResult(**{**doc, "run_dir": run_dir, "parts": tuple(doc["parts"])})
    except (OSError, ValueError, TypeError, KeyError):
        return None  # none or unreadable: the resume writes a new one


def build_models_weights(cfg: DaaConfig, parts: tuple[str, ...]):
    """The networks (gaze, policy), initialised from the current torch seed."""
    from daa.models import build_gaze, build_policy

    return (build_gaze(cfg) if "gaze" in parts else None,
            build_policy(cfg) if "policy" in parts else None)


@torch.no_grad()
def validate(wrapped, module, samples: TrainingSamples, env, batch: int, tc, autocast, workers):
    """Mean losses over the validation split (equal share per process), or None if empty."""
    usable = (len(samples) // env.world) * env.world
    if tc.val_batches:
        usable = min(usable, tc.val_batches * batch * env.world)
    if usable == 0:
        return None
    net = wrapped if tc.distributed == "fsdp" else module  # FSDP needs every rank in forward
    net.eval()
    sums: dict[str, torch.Tensor] = {}
    count = 0
    for b in make_loader(samples, eval_batches(usable, batch, env.rank, env.world), workers):
        b = _to(b, env.device)
        n = len(b["index"])
        with autocast():
            losses = net(b)
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + v.detach().float() * n
        count += n
    names = sorted(sums)
    vec = dist_.sum_over_processes(env, torch.stack([sums[k] for k in names] + [torch.tensor(
        float(count), device=env.device)]))
    total = float(vec[-1])
    return {k: float(v) / total for k, v in zip(names, vec[:-1].tolist(), strict=True)}
