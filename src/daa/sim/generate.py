"""`daa generate`: expert demonstrations written to a dataset, in parallel, resumable.

Worker processes simulate episodes and send the frames back; the parent alone writes
(the writer holds the dataset's lock). Episode k of a task is the k-th *successful*
candidate seed of that task, candidates taken in a fixed order, so a run that was
interrupted and resumed yields the same episodes as one that was not: finished seeds
(read back from the dataset) are skipped, failed candidates fail again the same way.
Results are written in the order their jobs were submitted, so any number of workers
writes the same dataset, episode for episode in the same order, as one worker.
Failures and errors are counted in the summary, never dropped silently.
"""

from __future__ import annotations

import hashlib
import math
import multiprocessing as mp
import os
import traceback
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.data.facts import recorded_antialias, recorded_controller_kp
from daa.data.schema import LIGHTINGS, Schema
from daa.errors import ConfigError, RenderError, UnknownNameError
from daa.sim.camera import StereoRig, calibration, one_render_thread_per_worker
from daa.sim.config import SimConfig
from daa.sim.tasks import GROUPS
from daa.sim.variations import TRAIN_BACKGROUNDS, Variation

VARIATION_KEYS = Variation.keys()
DEFAULT_VARIATIONS = {"lighting": LIGHTINGS, "background": TRAIN_BACKGROUNDS, "object_set": ("train",),
                      "clutter": ("none",), "table_height": ("standard",)}
"""Training data by default: every lighting, the training tablecloths, training objects, no
distractors, the standard table (`--variations clutter=none,some table_height=low,standard,high`
adds the others)."""


@dataclass
class TaskStats:
    """Per-task counts of one generation run."""

    attempted: int = 0
    """Candidate episodes simulated in this run."""
    kept: int = 0
    """Successful episodes written in this run."""
    failed: int = 0
    """Episodes whose expert did not succeed (not written)."""
    errors: int = 0
    """Episodes that raised an error (not written); see `GenerateSummary.errors`."""
    existing: int = 0
    """Episodes of this task already in the dataset before the run (resume)."""
    frames: int = 0
    """Frames written in this run."""

    @property
    def expert_success(self) -> float:
        done = self.kept + self.failed
        return self.kept / done if done else float("nan")


@dataclass
class GenerateSummary:
    """What `generate` did, per task, with the errors it met."""

    tasks: dict[str, TaskStats] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    """One line per error: task, seed and message."""

    def table(self) -> str:
        w = max([12, *(len(name) + 2 for name in self.tasks)])
        head = f"{'task':<{w}}{'existing':>9}{'attempted':>10}{'kept':>6}{'failed':>7}{'errors':>7}{'success':>9}{'len':>6}"
        lines = [head, "-" * len(head)]
        for name, s in self.tasks.items():
            rate = f"{s.expert_success:.1%}" if s.attempted else "-"  # nothing was left to do
            length = f"{s.frames / s.kept:.1f}" if s.kept else "-"
            lines.append(f"{name:<{w}}{s.existing:>9}{s.attempted:>10}{s.kept:>6}{s.failed:>7}{s.errors:>7}"
                         f"{rate:>9}{length:>6}")
        return "\n".join(lines)


def parse_variations(items: list[str] | dict | None) -> dict[str, tuple[str, ...]]:
    """`["lighting=easy,medium", "background=gray"]` (or a dict) -> full variation lists."""
    out = dict(DEFAULT_VARIATIONS)
    if not items:
        return out
    pairs = items.items() if isinstance(items, dict) else [_split(item) for item in items]
    for key, values in pairs:
        key = key.replace("-", "_")
        if key not in VARIATION_KEYS:
            raise UnknownNameError("variation", key, VARIATION_KEYS)
        values = tuple(values.split(",")) if isinstance(values, str) else tuple(values)
        for v in values:
            Variation(**{key: v})  # an unknown name is an UnknownNameError
        out[key] = values
    return out


def _split(item: str) -> tuple[str, str]:
    if "=" not in item:
        raise ConfigError(f"variation {item!r} must look like key=value[,value...], e.g. lighting=easy,medium")
    key, _, values = item.partition("=")
    return key.strip(), values.strip()


def candidate_seed(base_seed: int, task: str, index: int) -> int:
    """The index-th candidate seed of a task: stable across runs, machines and task lists."""
    digest = hashlib.sha256(f"{base_seed}:{task}:{index}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def task_variations(task: str, allowed: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    """The variations a task's episodes draw from: `allowed`, or the default scene alone for
    a group whose scene does not vary (gym-aloha's)."""
    from daa.sim.tasks import get_task

    if get_task(task).varies:
        return allowed
    return {key: (value,) for key, value in Variation().to_dict().items()}


def episode_variation(variations: dict[str, tuple[str, ...]], seed: int) -> dict[str, str]:
    """The variation an episode seed gets, drawn from the allowed lists."""
    rng = np.random.default_rng([seed, 11])
    return {key: str(rng.choice(variations[key])) for key in VARIATION_KEYS}


# --- worker side ---------------------------------------------------------------------------

_ENVS: dict = {}
"""This process's environments, by task and options: building one costs seconds, and a
worker runs many episodes. Keyed by the options too, so that two `generate` calls in one
process with different image sizes never share an env."""


def _simulate(task: str, seed: int, variation: dict, sim_options: dict, noise):
    """Run one expert episode in this process (envs are cached per task), with `noise`
    (`daa.sim.experts.CommandNoise`) on the executed commands, recorded in its metadata."""
    from daa.sim import make
    from daa.sim.experts import rollout

    try:
        key = (task, tuple(sorted(sim_options.items())))
        env = _ENVS.get(key)
        if env is None:
            env = _ENVS[key] = make(task, **sim_options)
        frames, success = rollout(env, seed, options=variation, noise=noise)
        u = env.unwrapped
        meta = u.episode_meta()
        if noise.sigma:
            meta.extra["command_noise_m"] = noise.sigma
        if noise.local_sigma:
            meta.extra["command_noise_local_m"] = noise.local_sigma
        if noise.active:
            meta.extra["command_noise_spares_holding"] = noise.spare_holding
        return task, seed, frames if success else None, u.instruction, meta, success, None
    except RenderError:  # no episode can be recorded: stop, do not count one failure per seed
        raise
    except Exception as e:  # reported in the summary with the seed that reproduces it
        return task, seed, None, "", None, False, f"{type(e).__name__}: {e} | {traceback.format_exc(limit=3)!r}"


# --- parent side ---------------------------------------------------------------------------


def dataset_schema(out: Path, height, width, depth, image_kind) -> Schema:
    """The schema to write with: what is given, the rest from a resumed dataset's info.json
    (or its first shard's, before the first merge of `--ray`; else the defaults), so
    `generate --out EXISTING` needs no repeated size."""
    from daa.data import layout
    from daa.sim.shards import shard_roots

    given = {"image_height": height, "image_width": width, "depth": depth, "image_kind": image_kind,
             "depth_storage": None}  # never asked for: the dataset's own, else the default form
    base = {"image_height": 360, "image_width": 640, "depth": True, "image_kind": "video",
            "depth_storage": "array"}
    root = out if (out / layout.INFO_PATH).is_file() else next(iter(shard_roots(out)), out)
    if (root / layout.INFO_PATH).is_file():
        stored = layout.schema_from_info(layout.load_info(root), root / layout.INFO_PATH)
        base = {k: getattr(stored, k) for k in base}
    return Schema(**{k: base[k] if v is None else v for k, v in given.items()})


def dataset_robot(tasks: list[str]) -> tuple[StereoRig, str]:
    """The head camera and the robot of the tasks' scenes: a dataset holds one of each, so
    tasks of different scenes (the robosuite tabletop, gym-aloha's) go to different datasets."""
    from daa.sim.tasks import get_task

    scenes: dict[tuple[StereoRig, str], list[str]] = {}
    for t in tasks:
        group = get_task(t)
        scenes.setdefault((group.rig, group.robot_type), []).append(t)
    if len(scenes) > 1:
        said = "; ".join(f"{robot}: {', '.join(names)}" for (_, robot), names in scenes.items())
        raise ConfigError(f"tasks of different robots and cameras ({said}): generate each into its own dataset")
    return next(iter(scenes)) if scenes else (StereoRig(), "dual_ur5e")


def dataset_kp(metas, requested: float | None, out) -> float:
    """The arm stiffness to record with: the existing episodes' (which must agree with
    `requested`), else `requested`, else the simulator's default."""
    recorded = {recorded_controller_kp(m) for m in metas} - {None}
    if len(recorded) > 1 or (recorded and requested is not None and recorded != {float(requested)}):
        raise ConfigError(f"{out}: its episodes were recorded with arm stiffness "
                          f"{', '.join(map(str, sorted(recorded)))}; a dataset holds one arm "
                          f"(got --kp {requested})")
    if recorded:
        return recorded.pop()
    return float(SimConfig.controller_kp if requested is None else requested)


def dataset_antialias(metas, requested: bool | None, out) -> bool:
    """Whether to render with multisampling: as the existing episodes were (which must agree
    with `requested`), else `requested`, else the simulator's default."""
    recorded = {recorded_antialias(m) for m in metas} - {None}
    if len(recorded) > 1 or (recorded and requested is not None and recorded != {requested}):
        said = "with and without" if len(recorded) > 1 else ("with" if True in recorded else "without")
        raise ConfigError(f"{out}: its episodes were rendered {said} antialiasing; a dataset is "
                          f"rendered one way (got {'--antialias' if requested else '--no-antialias'})")
    if recorded:
        return recorded.pop()
    return SimConfig.antialias if requested is None else bool(requested)


class Schedule:
    """Which candidate episodes to simulate next, and what became of those simulated.

    A task's candidates are taken in order, and one only while the episodes in flight, were
    they all to succeed, would still leave the task short: so the kept episodes are the
    first successful candidates, whichever worker finishes first."""

    def __init__(self, tasks: list[str], episodes: int, seed: int, allowed: dict[str, dict],
                 done: dict[str, set[int]], summary: GenerateSummary, max_attempts: float):
        self.tasks, self.seed, self.allowed, self.done, self.summary = tasks, seed, allowed, done, summary
        self.need = {t: max(0, episodes - len(done[t])) for t in tasks}
        self.cursor = dict.fromkeys(tasks, 0)
        self.budget = {t: int(max_attempts * self.need[t]) + 5 if self.need[t] else 0 for t in tasks}
        self.pending = dict.fromkeys(tasks, 0)

    def _next_job(self, t: str) -> tuple[str, int, dict] | None:
        while self.cursor[t] < 10**7:
            s = candidate_seed(self.seed, t, self.cursor[t])
            self.cursor[t] += 1
            if s not in self.done[t]:
                return t, s, episode_variation(self.allowed[t], s)
        return None

    def more(self, in_flight: float) -> list[tuple[str, int, dict]]:
        """The jobs (task, seed, variation) to start now, with `in_flight` jobs at most
        running or queued at once."""
        jobs = []
        for t in self.tasks:
            stats = self.summary.tasks[t]
            while (self.pending[t] < self.need[t] - stats.kept and stats.attempted < self.budget[t]
                   and sum(self.pending.values()) < in_flight):
                job = self._next_job(t)
                if job is None:
                    break
                stats.attempted += 1
                self.pending[t] += 1
                jobs.append(job)
        return jobs

    def finished(self, t: str, s: int, frames: int, success: bool, error: str | None) -> None:
        """Count a job's outcome: an error, a failed expert, or an episode of `frames` kept."""
        self.pending[t] -= 1
        stats = self.summary.tasks[t]
        if error is not None:
            stats.errors += 1
            self.summary.errors.append(f"{t} seed {s}: {error}")
        elif not success:
            stats.failed += 1
        else:
            stats.kept += 1
            stats.frames += frames
            self.done[t].add(s)


def generate(
    out: str | Path,
    tasks: list[str],
    episodes: int,
    workers: int | None = 1,
    variations: list[str] | dict | None = None,
    seed: int = 0,
    height: int | None = None,
    width: int | None = None,
    depth: bool | None = None,
    image_kind: str | None = None,
    max_attempts: float = 3.0,
    progress: bool = True,
    noise: float = 0.0,
    local_noise: float = 0.0,
    controller_kp: float | None = None,
    antialias: bool | None = None,
    command: str | None = None,
    ray_address: str | None = None,
) -> GenerateSummary:
    """Write `episodes` successful expert episodes per task to the dataset at `out`.

    `variations`: allowed values per variation (see parse_variations). A task stops after
    `max_attempts * episodes + 5` candidates of this run if its expert keeps failing.
    `noise`: std (m) of the DART-style command noise (`daa.sim.experts.CommandNoise`),
    recorded in each episode's metadata; 0 = clean demonstrations. `local_noise`: its std
    in local (precise-interaction) frames, where it otherwise only decays.
    `height`, `width`, `depth`, `image_kind`: the dataset's schema; None = the resumed
    dataset's, else 360, 640, True, "video" (a given value that differs from a resumed
    dataset's is a SchemaError).
    `controller_kp`: the arms' stiffness (`SimConfig.controller_kp`), recorded in each
    episode; None = the resumed dataset's, else the simulator's default. One dataset holds
    one arm: a resume with another stiffness is a ConfigError. `antialias`: render with
    multisampling (`SimConfig.antialias`), recorded and resumed the same way.
    `command`: the command line, recorded in the dataset card (`README.md`, rewritten from
    the whole dataset at the end of every call: `daa.data.card`).
    `workers`: simulating processes on this machine, or with `ray_address` Ray workers, each
    writing its own shard under `out/shards/` that is merged into `out` at the end
    (`daa.sim.shards`); None = one per CPU (of the Ray cluster). `ray_address`: None = no
    Ray; `daa.cluster.LOCAL` ("") = `ray.init()`; else the address of a running cluster.
    Both give the dataset the process pool gives, episode for episode.
    """
    from daa.data.card import write_dataset_card
    from daa.data.episode import task_and_seed
    from daa.data.writer import DatasetWriter
    from daa.sim.experts import CommandNoise

    for t in tasks:
        if t not in GROUPS:
            raise UnknownNameError("task", t, GROUPS)
    if noise < 0 or local_noise < 0:
        raise ConfigError(f"noise and local noise must be >= 0 (metres), got {noise} and {local_noise}")
    if episodes < 0 or (workers is not None and workers < 1):
        raise ConfigError(f"episodes must be >= 0 and workers >= 1, got {episodes} and {workers}")
    if ray_address is None and workers is None:
        workers = os.cpu_count() or 1
    allowed = parse_variations(variations)
    command_noise = CommandNoise(noise, local_sigma=local_noise)
    schema = dataset_schema(Path(out), height, width, depth, image_kind)
    height, width, depth = schema.image_height, schema.image_width, schema.depth
    rig, robot = dataset_robot(tasks)
    calib = calibration(rig, width, height)
    summary = GenerateSummary(tasks={t: TaskStats() for t in tasks})

    with DatasetWriter(out, schema, calib, robot_type=robot) as writer:
        if writer.robot_type != robot:
            raise ConfigError(f"{out}: its episodes are of robot {writer.robot_type}; tasks "
                              f"{', '.join(tasks)} are of {robot}: generate them into another dataset")
        metas = writer.episode_metas()
        if ray_address is not None:
            from daa.sim.shards import shard_metas

            metas += shard_metas(Path(out), schema)
        done: dict[str, set[int]] = {t: set() for t in tasks}
        for key in map(task_and_seed, metas):
            if key is not None and key[0] in done:
                done[key[0]].add(key[1])
        kp = dataset_kp(metas, controller_kp, out)
        sim_options = {"height": height, "width": width, "depth": depth, "controller_kp": kp,
                       "antialias": dataset_antialias(metas, antialias, out)}
        for t in tasks:
            summary.tasks[t].existing = len(done[t])
        schedule = Schedule(tasks, episodes, seed, {t: task_variations(t, allowed) for t in tasks}, done,
                            summary, max_attempts)
        bar = tqdm(total=sum(schedule.need.values()), desc="episodes", unit="ep", disable=not progress)

        def finished(t: str, s: int, frames: int, success: bool, error: str | None) -> None:
            schedule.finished(t, s, frames, success, error)
            bar.update(int(success and error is None))
            bar.set_postfix(failed=sum(x.failed for x in summary.tasks.values()),
                            errors=sum(x.errors for x in summary.tasks.values()), refresh=False)

        def handle(result) -> None:  # a job run here or in the pool: the parent writes
            t, s, frames, instruction, meta, success, error = result
            if success and error is None:
                writer.write_episode(frames, instruction, meta)
            finished(t, s, len(frames["action"]) if success and error is None else 0, success, error)

        if ray_address is not None:
            from daa.sim.shards import generate_on_ray

            generate_on_ray(ray_address, workers, writer, schedule, sim_options, command_noise, finished,
                            progress)
        elif workers == 1:
            queue = schedule.more(math.inf)  # one process runs its queue of (cheap) jobs one by one
            while queue:
                handle(_simulate(*queue.pop(0), sim_options, command_noise))
                queue += schedule.more(math.inf)
        else:
            ctx = mp.get_context("spawn")  # OpenGL contexts do not survive fork
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=one_render_thread_per_worker,
                                     initargs=(workers,)) as pool:
                # Handled in submission order, as one worker would: the dataset's episode
                # order (and so every training split and batch) does not depend on which
                # worker finished first. Later jobs keep the other workers busy meanwhile.
                # Jobs in the pool at once: enough to keep every worker busy while the parent
                # writes, few enough that finished episodes (10-50 MB each) cannot pile up
                # in memory when writing is the slower side.
                futures: deque[Future] = deque()

                def submit(jobs) -> None:
                    futures.extend(pool.submit(_simulate, *job, sim_options, command_noise) for job in jobs)

                submit(schedule.more(2 * workers))
                while futures:
                    handle(futures.popleft().result())
                    submit(schedule.more(2 * workers))
        bar.close()
    write_dataset_card(out, command)
    return summary
