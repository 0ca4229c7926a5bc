"""Seeded fuzzing of a small dataset: byte flips, truncations and overwrites of each of its
files. What must hold for every mutation: `validate --deep` never crashes (it reports
problems, one line each), and a dataset it passes reads back exactly what was written
(frames, metadata, instruction): no corruption is accepted and returned as data."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from daa.data.reader import DaaDataset
from daa.data.schema import Schema
from daa.data.synthetic import write_sample_dataset
from daa.data.validate import validate_dataset
from daa.errors import DaaError

MUTATIONS = 160


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz") / "ds"
    write_sample_dataset(root, episodes=2, length=6, schema=Schema(image_height=24, image_width=32))
    return root, read_all(root)


def read_all(root) -> list:
    with DaaDataset(root) as ds:
        return [(ds.episode(ep), ds.episode_meta(ep).to_dict(), ds.episode_task(ep))
                for ep in range(ds.num_episodes)]


def mutate(path, rng: np.random.Generator) -> str:
    data = bytearray(path.read_bytes())
    how = rng.choice(["flip", "flip", "truncate", "overwrite"])
    if how == "truncate" or not data:
        path.write_bytes(bytes(data[: int(rng.integers(0, max(1, len(data))))]))
        return "truncate"
    at = int(rng.integers(0, len(data)))
    if how == "flip":
        data[at] ^= 1 << int(rng.integers(0, 8))
    else:
        n = int(rng.integers(1, 64))
        data[at : at + n] = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
    return how


def same(a, b) -> bool:
    for (fa, ma, ta), (fb, mb, tb) in zip(a, b, strict=True):
        if ma != mb or ta != tb or fa.keys() != fb.keys():
            return False
        if any(not np.array_equal(fa[k], fb[k], equal_nan=True) for k in fa):
            return False
    return True


def test_no_mutation_crashes_validate_or_is_accepted_and_read_wrong(original, tmp_path):
    root, written = original
    files = sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file() and p.name != ".lock")
    rng = np.random.default_rng(0)
    accepted_wrong, rejected = [], 0
    for i in range(MUTATIONS):
        work = tmp_path / f"m{i}"
        shutil.copytree(root, work)
        rel = files[int(rng.integers(0, len(files)))]
        how = mutate(work / rel, rng)
        problems = validate_dataset(work, deep=True)  # any exception fails the test
        if problems:
            rejected += 1
        else:
            try:
                ok = same(read_all(work), written)
            except DaaError:
                ok = False  # valid, then unreadable: as bad as wrong data
            if not ok:
                accepted_wrong.append(f"{how} {rel}")
        shutil.rmtree(work)
    assert not accepted_wrong, accepted_wrong
    assert rejected > MUTATIONS // 2  # most mutations do damage, and they are seen
