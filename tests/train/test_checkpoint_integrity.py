"""Integrity of checkpoints: trainer.json records a SHA-256 of every tensor file, and a
flipped byte is a CheckpointError naming the file, on resume (`load_checkpoint`) and for
evaluation (`load_models`) (issue 13, item 5: 8 flipped bytes in policy.safetensors passed
`--resume` and `eval`). Nothing is trained: models are built and saved as they are."""

from __future__ import annotations

import json
import re
import shutil
import struct

import numpy as np
import pytest
import torch
from torch import nn

from daa.checksum import sha256_file
from daa.data.normalize import Normalizer
from daa.errors import CheckpointError
from daa.train.checkpoint import (
    check_resumable,
    load_checkpoint,
    load_models,
    save_checkpoint,
)

TRAINER = {
    "format": 1, "step": 1, "epoch": 0, "step_in_epoch": 1, "steps_per_epoch": 8,
    "total_steps": 16, "global_batch": 4, "world": 1, "grad_accum": 1, "parts": ["policy"],
    "train_episodes": [0, 1, 2], "val_episodes": [3], "view": "v", "view_key": "k",
    "scaler": None, "last_val": None,
}
TENSOR_FILES = ("policy.safetensors", "optimizer.safetensors", "rng.safetensors")


class One(nn.Module):
    def __init__(self, policy: nn.Module | None = None):
        super().__init__()
        self.policy = policy if policy is not None else nn.Linear(3, 2)
        self.gaze = None


def stepped(module: nn.Module) -> torch.optim.Optimizer:
    opt = torch.optim.AdamW(module.parameters())
    for p in module.parameters():
        p.grad = torch.ones_like(p)
    opt.step()
    return opt


def flip_tensor_bytes(path, count=8):
    """Flip `count` bytes in the tensor data of a safetensors file (past its JSON header), so
    the file still parses and only the numbers change."""
    data = bytearray(path.read_bytes())
    start = 8 + struct.unpack("<Q", data[:8])[0]
    assert len(data) - start >= count, "no tensor data"
    for i in np.linspace(start, len(data) - 1, count).astype(int):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


def trainer_json(ckpt) -> dict:
    return json.loads((ckpt / "trainer.json").read_text())


@pytest.fixture
def ckpt(tmp_path):
    torch.manual_seed(0)
    m = One()
    return save_checkpoint(tmp_path / "run", m, stepped(m), TRAINER)


def load(ckpt):
    fresh = One()
    return load_checkpoint(ckpt, fresh, torch.optim.AdamW(fresh.parameters()))


def test_trainer_json_records_the_sha256_of_every_tensor_file(ckpt):
    sums = trainer_json(ckpt)["sha256"]
    assert sorted(sums) == sorted(TENSOR_FILES)
    for name, digest in sums.items():
        assert sha256_file(ckpt / name) == digest, name
    assert check_resumable(ckpt)["step"] == 1
    assert load(ckpt)["step"] == 1  # untouched: loads


@pytest.mark.parametrize("name", TENSOR_FILES)
def test_load_checkpoint_refuses_a_flipped_tensor_file_naming_it(ckpt, name):
    flip_tensor_bytes(ckpt / name)
    with pytest.raises(CheckpointError,
                       match=rf"{re.escape(str(ckpt / name))}: SHA-256 .* recorded in trainer\.json"):
        load(ckpt)


def test_a_checkpoint_without_checksums_still_loads(ckpt):
    state = trainer_json(ckpt)
    del state["sha256"]  # as saved before they were recorded
    (ckpt / "trainer.json").write_text(json.dumps(state))
    assert load(ckpt)["step"] == 1


@pytest.mark.parametrize("sums", [[], {"policy.safetensors": "abc"}, {"policy.safetensors": 1}])
def test_a_malformed_checksum_record_names_trainer_json(ckpt, sums):
    (ckpt / "trainer.json").write_text(json.dumps(TRAINER | {"sha256": sums}))
    for check in (check_resumable, load):
        with pytest.raises(CheckpointError, match=r"trainer\.json: sha256 must map"):
            check(ckpt)


def test_a_tensor_file_without_a_recorded_checksum_is_refused(ckpt):
    state = trainer_json(ckpt)
    del state["sha256"]["optimizer.safetensors"]
    (ckpt / "trainer.json").write_text(json.dumps(state))
    with pytest.raises(CheckpointError, match=r"optimizer\.safetensors: no SHA-256 recorded"):
        load(ckpt)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A run folder as evaluation reads it (config, normaliser, checkpoint), from a policy
    built with the small test config and saved untrained."""
    from daa.config import preset
    from daa.train.modules import build_models

    cfg = preset("tiny").override([
        "language.encoder=hash", "language.dim=32", "gaze.image_height=48",
        "gaze.image_width=64", "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32",
    ])
    out = tmp_path_factory.mktemp("integrity") / "run"
    out.mkdir()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        _, _, policy = build_models(cfg, ("policy",))
        module = One(policy)
        save_checkpoint(out, module, torch.optim.AdamW(module.parameters()), TRAINER)
    finally:
        torch.set_num_threads(threads)
    cfg.to_json(out / "config.json")
    rng = np.random.default_rng(0)
    states = rng.normal(size=(16, 20)).astype(np.float32)
    Normalizer.from_arrays(states, rng.normal(size=(16, 20)).astype(np.float32) * 0.01).save(out)
    return out


def test_load_models_checks_the_policy_weights(run, tmp_path):
    _, gaze, policy, _, _ = load_models(run)  # untouched: loads
    assert gaze is None and policy is not None
    broken = shutil.copytree(run, tmp_path / "broken")
    path = broken / "checkpoint" / "policy.safetensors"
    flip_tensor_bytes(path)
    with pytest.raises(CheckpointError, match=rf"{re.escape(str(path))}: SHA-256 .* the file is damaged"):
        load_models(broken)
