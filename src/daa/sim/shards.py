"""`daa generate --ray`: the episodes simulated on a Ray cluster, each worker writing its own
shard, the shards merged into the dataset at the end.

The driver (the `generate` call) keeps the process pool's schedule (`generate.Schedule`: a
task's k-th episode is its k-th successful candidate seed) and sends each job to the least
busy worker, a Ray actor (`ShardWorker`) that simulates it and writes a kept episode to its
own dataset, `OUT/shards/worker-NNN`, through the one crash-safe `DatasetWriter`; only counts
come back, never frames. A worker killed mid-episode loses that episode (its files are
orphans that the shard's next writer removes); Ray starts it again and retries the job, and
an episode its shard holds already is not simulated twice. Stopped altogether, a rerun
reads the seeds of OUT and of every shard and skips them.

The shards are then merged into OUT (`daa.data.merge.append_datasets`) by task (in the
order asked), then candidate seed: the episodes and the order of the process pool wherever
no candidate failed (there, the pool writes the next candidate later, after other tasks'
episodes when their jobs were queued first). Episodes OUT holds already (a merge that was
stopped) are skipped; then the shards are deleted.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

from daa.data import layout
from daa.data.episode import task_and_seed
from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema, StereoCalibration
from daa.errors import SchemaError
from daa.sim.generate import Schedule, _simulate, candidate_seed

SHARDS = "shards"
"""The folder of the workers' shards inside the dataset being generated."""


def shard_roots(out: Path) -> list[Path]:
    """The shards under `out` holding committed episodes, in name order."""
    folder = Path(out) / SHARDS
    return sorted(p for p in folder.iterdir() if (p / layout.INFO_PATH).is_file()) if folder.is_dir() else []


def shard_metas(out: Path, schema: Schema) -> list[EpisodeMeta]:
    """Every episode's metadata in the shards under `out`, which must hold `schema`."""
    metas = []
    for root in shard_roots(out):
        ds = DaaDataset(root)
        if ds.schema != schema:
            raise SchemaError(root, f"shard of schema {ds.schema}, this run writes {schema}: "
                                    "generate with the shard's size, or remove it")
        metas += [ds.episode_meta(ep) for ep in range(ds.num_episodes)]
        ds.close()
    return metas


class ShardWorker:
    """One Ray worker: simulates the jobs it is sent, in order, and writes the kept episodes
    to its own shard at `root`."""

    def __init__(self, root: str, schema: Schema, calibration: StereoCalibration,
                 sim_options: dict, noise, robot_type: str = "dual_ur5e"):
        from daa.data.writer import DatasetWriter

        self.writer = DatasetWriter(root, schema, calibration, robot_type=robot_type)
        self.sim_options, self.noise = sim_options, noise
        self.held = {task_and_seed(m) for m in self.writer.episode_metas()}

    def run(self, task: str, seed: int, variation: dict) -> tuple[str, int, int, bool, str | None]:
        """(task, seed, frames kept, success, error) of one job (`Schedule.finished`'s)."""
        if (task, seed) in self.held:  # a job retried after this worker died having written it
            with DaaDataset(self.writer.root) as ds:
                ep = next(e for e in range(ds.num_episodes) if task_and_seed(ds.episode_meta(e)) == (task, seed))
                return task, seed, ds.episode_length(ep), True, None
        t, s, frames, instruction, meta, success, error = _simulate(task, seed, variation, self.sim_options,
                                                                    self.noise)
        if not success or error is not None:
            return t, s, 0, success, error
        self.writer.write_episode(frames, instruction, meta)
        self.held.add((task, seed))
        return t, s, len(frames["action"]), True, None

    def close(self) -> None:
        self.writer.close()


def candidate_order(tasks: list[str], base_seed: int, metas: list[EpisodeMeta]) -> Callable[[EpisodeMeta], tuple]:
    """A sort key of `metas`: by task in the order of `tasks`, then by candidate index (of
    `base_seed`). Candidates are looked through as far as ten per episode of the task, and
    1000: a seed not found so far (another base seed's, or behind more failures than that)
    sorts after the ones found, by seed, as do other tasks, by name."""
    wanted: dict[str, set[int]] = {t: set() for t in tasks}
    for key in map(task_and_seed, metas):
        if key is not None and key[0] in wanted:
            wanted[key[0]].add(key[1])
    index: dict[str, dict[int, int]] = {}
    for task, seeds in wanted.items():
        found, i = {}, 0
        while len(found) < len(seeds) and i < 10 * len(seeds) + 1000:
            s = candidate_seed(base_seed, task, i)
            if s in seeds:
                found.setdefault(s, i)
            i += 1
        index[task] = found

    def rank(meta: EpisodeMeta) -> tuple:
        key = task_and_seed(meta)
        if key is None or key[0] not in index:
            return (len(tasks), *(key or ("", -1)))
        task, seed = key
        return (tasks.index(task), index[task].get(seed, 10**9), seed)

    return rank


def generate_on_ray(address: str, workers: int | None, writer, schedule: Schedule, sim_options: dict,
                    noise, finished: Callable, progress: bool) -> None:
    """Run `schedule`'s jobs on `workers` Ray workers (None = one per CPU of the cluster at
    `address`), counting each outcome with `finished`; then merge the shards into `writer`'s
    dataset and delete them."""
    from daa.data.merge import append_datasets
    from daa.data.writer import remove_dataset

    out = writer.root
    if any(schedule.need.values()):  # else no Ray to start: only shards to merge, if any
        _simulate_on_ray(address, workers, writer, schedule, sim_options, noise, finished)
    shards = [DaaDataset(root) for root in shard_roots(out)]
    try:
        metas = [ds.episode_meta(ep) for ds in shards for ep in range(ds.num_episodes)]
        order = candidate_order(schedule.tasks, schedule.seed, metas)
        append_datasets(writer, shards, skip_existing=True, order=order, progress=progress)
    finally:
        for ds in shards:
            ds.close()
    if (out / SHARDS).is_dir():
        for root in sorted((out / SHARDS).iterdir()):
            remove_dataset(root)
        shutil.rmtree(out / SHARDS)


def _simulate_on_ray(address: str, workers: int | None, writer, schedule: Schedule, sim_options: dict,
                     noise, finished: Callable) -> None:
    """The schedule's jobs on Ray workers, least busy first, two queued on each (the next
    one waits on the worker, not on a round trip to this process)."""
    from daa.cluster import actor_options, first_done, ray_session, worker_count

    with ray_session(address) as ray:
        n = worker_count(ray, workers)
        jobs = schedule.more(2 * n)
        if not jobs:
            return
        actor = ray.remote(**actor_options())(ShardWorker)
        actors = [actor.remote(str(writer.root / SHARDS / f"worker-{i:03d}"), writer.schema, writer.calibration,
                               sim_options, noise, writer.robot_type) for i in range(n)]
        load = [0] * n
        pending: dict = {}

        def submit(jobs) -> None:
            for job in jobs:
                i = min(range(n), key=load.__getitem__)
                load[i] += 1
                pending[actors[i].run.remote(*job)] = i

        try:
            submit(jobs)
            while pending:
                i, result = first_done(ray, pending)
                load[i] -= 1
                finished(*result)
                submit(schedule.more(2 * n))
            ray.get([a.close.remote() for a in actors])  # the shards' locks, before the merge
        finally:  # a caller's Ray session lives on: its CPUs must not stay taken
            for a in actors:
                ray.kill(a)
