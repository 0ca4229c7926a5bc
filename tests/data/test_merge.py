"""`daa dataset merge`: shards joined into the dataset one writer would have written."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest

from daa.data import cli
from daa.data.merge import merge_datasets
from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode, sample_calibration
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter
from daa.errors import DatasetError, SchemaError

SCHEMA = Schema(image_height=32, image_width=48, depth=True)
TASKS = {"grasp": "grasp the red nut", "place": "place the nut on the plate"}


def episode(task: str, seed: int, schema: Schema = SCHEMA):
    """The frames, instruction and metadata of a scripted episode: a function of its seed."""
    frames = make_episode(schema, 4 + seed % 7, np.random.default_rng(seed))
    meta = EpisodeMeta(task_group=task, seed=seed, extra={"controller_kp": 700.0})
    return frames, TASKS[task], meta


def write(root, episodes, schema: Schema = SCHEMA):
    with DatasetWriter(root, schema, sample_calibration(schema)) as w:
        for task, seed in episodes:
            w.write_episode(*episode(task, seed, schema))
    return root


def daa(argv: list[str]):
    parser = argparse.ArgumentParser(prog="daa")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_merged_shards_are_the_dataset_one_writer_writes(tmp_path):
    """Episodes renumbered, tasks table joined, statistics and checksums recomputed: the
    merge of two shards in the order one writer took is that writer's dataset, its data
    files byte for byte, its videos the shards' (an H.264 encoding of the same frames is
    not always the same bytes)."""
    order = [("grasp", 1), ("place", 2), ("grasp", 3), ("place", 4), ("grasp", 5)]
    whole = write(tmp_path / "whole", order)
    a = write(tmp_path / "a", [("grasp", 3), ("place", 2)])
    b = write(tmp_path / "b", [("grasp", 5), ("place", 4), ("grasp", 1)])
    rank = {seed: i for i, (_, seed) in enumerate(order)}
    s = merge_datasets([a, b], tmp_path / "m", order=lambda meta: rank[meta.seed])
    assert (s.sources, s.episodes, s.skipped) == (2, 5, 0)
    assert validate_dataset(tmp_path / "m", deep=True) == []

    def info(root):
        info = json.loads((root / "meta" / "info.json").read_text())
        return info, info["daa"].pop("checksums")["files"]

    (merged_info, merged_sums), (one_info, one_sums) = info(tmp_path / "m"), info(whole)
    assert merged_info == one_info
    assert {k: v for k, v in merged_sums.items() if k.startswith("data/")} == \
        {k: v for k, v in one_sums.items() if k.startswith("data/")}
    shard_sums = {(root, k): v for root in (a, b) for k, v in info(root)[1].items()}
    assert merged_sums["videos/observation.images.left/chunk-000/file-000.mp4"] == \
        shard_sums[(b, "videos/observation.images.left/chunk-000/file-002.mp4")]  # (grasp, 1)
    assert json.loads((whole / "meta" / "stats.json").read_text()) == \
        json.loads((tmp_path / "m" / "meta" / "stats.json").read_text())
    merged, one, shard_b = DaaDataset(tmp_path / "m"), DaaDataset(whole), DaaDataset(b)
    assert merged.tasks == one.tasks and merged.episodes == one.episodes
    for ep in range(5):
        for key, value in one.episode(ep, cameras=()).items():
            np.testing.assert_array_equal(merged.episode(ep, cameras=())[key], value, err_msg=key)
    for key in SCHEMA.features:  # (grasp, 1), with its video frames
        np.testing.assert_array_equal(merged.episode(0)[key], shard_b.episode(2)[key], err_msg=key)

    unordered = merge_datasets([a, b], tmp_path / "u")  # source after source
    assert unordered.frames == one.num_frames
    assert [m["seed"] for m in DaaDataset(tmp_path / "u").episodes] == [3, 2, 5, 4, 1]


def test_a_shard_of_another_image_size_or_arm_is_refused_naming_it(tmp_path):
    a = write(tmp_path / "a", [("grasp", 1)])
    small = write(tmp_path / "small", [("grasp", 2)], Schema(image_height=16, image_width=48, depth=True))
    with pytest.raises(SchemaError, match=r"small: image_height 16 differs from 32 of .*/m;"):
        merge_datasets([a, small], tmp_path / "m")
    stiff = tmp_path / "stiff"
    with DatasetWriter(stiff, SCHEMA, sample_calibration(SCHEMA)) as w:
        frames, task, meta = episode("grasp", 3)
        meta.extra["controller_kp"] = 2500.0
        w.write_episode(frames, task, meta)
    with pytest.raises(SchemaError, match=r"stiff: arm stiffness differs \(2500.0,\) from \(700.0,\)"):
        merge_datasets([a, stiff], tmp_path / "m")
    assert not (tmp_path / "m" / "meta").exists()  # refused before anything was written


def test_a_scripted_episode_twice_is_refused_and_skip_existing_resumes_a_merge(tmp_path):
    a = write(tmp_path / "a", [("grasp", 1), ("place", 2)])
    b = write(tmp_path / "b", [("grasp", 3), ("place", 2)])
    with pytest.raises(DatasetError, match=r"b: episode 1 \(place, seed 2\) is episode 1 of .*/a too"):
        merge_datasets([a, b], tmp_path / "m")
    c = write(tmp_path / "c", [("grasp", 4)])
    merge_datasets([a], tmp_path / "m")
    with pytest.raises(DatasetError, match=r"is in .*/m already"):
        merge_datasets([a, c], tmp_path / "m")
    s = merge_datasets([a, c], tmp_path / "m", skip_existing=True)
    assert (s.episodes, s.skipped) == (1, 2)
    assert [m["seed"] for m in DaaDataset(tmp_path / "m").episodes] == [1, 2, 4]
    assert validate_dataset(tmp_path / "m", deep=True) == []


def test_a_persons_episodes_on_one_seed_are_not_duplicates(tmp_path):
    """At `daa teleop` a person records what they do, not what the seed decides."""
    roots = []
    for name in ("alice", "bob"):
        with DatasetWriter(tmp_path / name, SCHEMA, sample_calibration(SCHEMA)) as w:
            frames, task, meta = episode("grasp", 1)
            w.write_episode(frames, task, dataclasses.replace(meta, source="human"))
        roots.append(tmp_path / name)
    assert merge_datasets(roots, tmp_path / "m").episodes == 2


def test_merge_on_the_command_line_writes_a_valid_dataset_with_its_card(tmp_path, capsys):
    a = write(tmp_path / "a", [("grasp", 1)])
    b = write(tmp_path / "b", [("place", 2)])
    done = daa(["dataset", "merge", str(a), str(b), "--out", str(tmp_path / "m")])
    assert "2 episodes" in done.figures and "from 2 datasets" in done.figures
    assert daa(["dataset", "validate", "--deep", str(tmp_path / "m")]) == 0
    assert "- episodes: 2," in (tmp_path / "m" / "README.md").read_text()


def test_batched_commits_span_episode_table_files_and_show_episodes_only_once_committed(tmp_path, monkeypatch):
    """A merge commits every COMMIT_EVERY episodes: readers see none of a batch until its
    commit, and a batch that crosses into a new episodes-table file writes both files."""
    from daa.data import layout, merge

    monkeypatch.setattr(layout, "CHUNKS_SIZE", 2)  # episode rows per meta file (1000)
    monkeypatch.setattr(merge, "COMMIT_EVERY", 3)
    a = write(tmp_path / "a", [("grasp", s) for s in range(1, 6)])
    merge_datasets([a], tmp_path / "m")
    assert validate_dataset(tmp_path / "m", deep=True) == []
    assert [m["seed"] for m in DaaDataset(tmp_path / "m").episodes] == [1, 2, 3, 4, 5]
    assert len(list((tmp_path / "m" / "meta" / "episodes").rglob("*.parquet"))) == 3

    with DatasetWriter(tmp_path / "m", SCHEMA) as w, w.batched(10):
        w.copy_episode(DaaDataset(write(tmp_path / "b", [("place", 9)])), 0)
        assert DaaDataset(tmp_path / "m").num_episodes == 5  # not committed yet
    assert DaaDataset(tmp_path / "m").num_episodes == 6
