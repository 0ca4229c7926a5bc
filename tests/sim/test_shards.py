"""`daa generate --ray`: Ray workers writing shards, merged into the process pool's dataset."""

from __future__ import annotations

import numpy as np
import pytest

from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import write_sample_dataset
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter
from daa.errors import SchemaError
from daa.sim.camera import StereoRig, calibration
from daa.sim.config import SimConfig
from daa.sim.experts import CommandNoise
from daa.sim.generate import candidate_seed, episode_variation, generate, parse_variations
from daa.sim.shards import SHARDS, ShardWorker, candidate_order

H, W = 36, 64
TASKS = ["grasp", "bottle"]


def test_candidate_order_is_by_task_then_candidate_index_with_strangers_last():
    def meta(task, seed):
        return EpisodeMeta(task_group=task, seed=seed)

    eps = [meta("bottle", candidate_seed(0, "bottle", 0)), meta("grasp", candidate_seed(0, "grasp", 7)),
           meta("place", 5), meta("grasp", 12345), meta("grasp", candidate_seed(0, "grasp", 2))]
    ranked = sorted(eps, key=candidate_order(TASKS, 0, eps))
    assert [(m.task_group, m.seed) for m in ranked] == [
        ("grasp", candidate_seed(0, "grasp", 2)), ("grasp", candidate_seed(0, "grasp", 7)),
        ("grasp", 12345), ("bottle", candidate_seed(0, "bottle", 0)), ("place", 5)]


def test_a_shard_of_another_image_size_is_refused_before_any_worker_starts(tmp_path):
    out = tmp_path / "d"
    DatasetWriter(out, Schema(H, W, True)).close()  # the dataset folder, as generate makes it
    write_sample_dataset(out / SHARDS / "worker-000", episodes=1, length=3, schema=Schema(16, 24, True))
    with pytest.raises(SchemaError, match=r"worker-000: shard of schema .* this run writes"):
        generate(out, ["grasp"], 1, height=H, width=W, progress=False, ray_address="")


@pytest.mark.slow
def test_ray_workers_resume_a_stopped_run_and_write_the_process_pools_dataset(tmp_path, local_ray):
    """Each worker writes its own shard; a rerun skips what the shards hold; the merge is the
    dataset `--workers 2` writes, episode for episode in the same order."""
    pool = generate(tmp_path / "pool", TASKS, 2, workers=2, height=H, width=W, progress=False)
    assert not pool.errors and all(s.failed == 0 for s in pool.tasks.values())  # else the orders may differ

    out = tmp_path / "ray"
    DatasetWriter(out, Schema(H, W, True)).close()
    seed = candidate_seed(0, "grasp", 0)  # what a run stopped after one episode leaves
    options = {"height": H, "width": W, "depth": True, "controller_kp": SimConfig.controller_kp}
    worker = ShardWorker(str(out / SHARDS / "worker-007"), Schema(H, W, True), calibration(StereoRig(), W, H),
                         options, CommandNoise(0.0))
    assert worker.run("grasp", seed, episode_variation(parse_variations(None), seed))[3]
    worker.close()

    summary = generate(out, TASKS, 2, workers=2, progress=False, ray_address="")
    assert summary.tasks["grasp"].existing == 1 and summary.tasks["grasp"].attempted == 1
    assert summary.tasks["bottle"].kept == 2 and not summary.errors
    assert not (out / SHARDS).exists()
    assert validate_dataset(out, deep=True) == []
    a, b = DaaDataset(tmp_path / "pool"), DaaDataset(out)
    assert a.episodes == b.episodes and a.tasks == b.tasks
    for ep in range(a.num_episodes):
        x, y = a.episode(ep), b.episode(ep)
        for key in a.schema.features:
            if key in a.camera_keys:  # lossy video: the same frames, encoded twice
                assert np.abs(x[key].astype(int) - y[key].astype(int)).mean() < 1.0, key
            else:
                np.testing.assert_array_equal(x[key], y[key], err_msg=key)

    again = generate(out, TASKS, 2, progress=False, ray_address="")
    assert sum(s.attempted for s in again.tasks.values()) == 0 and DaaDataset(out).num_episodes == 4
