"""Damaged JSON in a run's checkpoint folder is a one-line `CheckpointError` naming the file.

Run folders are built by hand (config.json + checkpoint/*.json): nothing is trained.
"""

import json

import pytest
import torch
from torch import nn

from daa.cli import main
from daa.config import preset
from daa.errors import CheckpointError
from daa.train.checkpoint import load_checkpoint, read_trainer_state, save_checkpoint

TRAINER = {
    "format": 1, "step": 3, "epoch": 0, "step_in_epoch": 3, "steps_per_epoch": 8,
    "total_steps": 16, "global_batch": 4, "world": 1, "grad_accum": 1, "parts": ["policy"],
    "train_episodes": [0, 1, 2], "val_episodes": [3], "view": "v", "view_key": "k",
    "scaler": None, "last_val": None,
}
OPTIMIZER = {"param_groups": [{"lr": 1e-3, "betas": [0.9, 0.999], "params": ["policy.w"]}],
             "state_extra": {}}
GOOD = {"trainer.json": json.dumps(TRAINER, indent=1).encode(),
        "optimizer.json": json.dumps(OPTIMIZER, indent=1).encode()}

DAMAGE = {
    "truncated": (lambda b: b[: len(b) // 2], "not valid JSON"),
    "not UTF-8": (lambda b: b"\xff\xfe" + b[2:], "not UTF-8"),
    "empty": (lambda b: b"", "not valid JSON"),
    "a list": (lambda b: b"[1, 2]", "not a JSON object"),
}


def run_folder(root, **files):
    """A run folder holding only what `--resume` reads before the dataset."""
    root.mkdir(parents=True)
    preset("tiny").to_json(root / "config.json")
    (root / "checkpoint").mkdir()
    for name, data in (GOOD | {k.replace("_", "."): v for k, v in files.items()}).items():
        (root / "checkpoint" / name).write_bytes(data)
    return root


def resume(run, tmp_path, capsys):
    rc = main(["train", "all", "--data", str(tmp_path / "no-data"), "--out", str(run), "--resume",
               "--no-progress"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 1 and len(lines) == 1 and lines[0].startswith("daa: error: "), err
    return lines[0]


@pytest.mark.parametrize("name", ["trainer.json", "optimizer.json"])
@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_checkpoint_json_is_one_line_naming_it(name, damage, tmp_path, capsys):
    spoil, why = DAMAGE[damage]
    run = run_folder(tmp_path / "run", **{name.replace(".", "_"): spoil(GOOD[name])})
    line = resume(run, tmp_path, capsys)
    assert str(run / "checkpoint" / name) in line and why in line, line
    assert not (tmp_path / "no-data").exists()  # refused before the dataset is opened


def test_an_empty_object_as_trainer_json_names_what_is_missing(tmp_path, capsys):
    run = run_folder(tmp_path / "run", trainer_json=b"{}")
    line = resume(run, tmp_path, capsys)
    assert "trainer.json" in line and "missing" in line and "step" in line and "view_key" in line


@pytest.mark.parametrize("key, value", [("step", -1), ("step", "3"), ("global_batch", True),
                                        ("train_episodes", {"0": 1}), ("view_key", 7),
                                        ("last_val", [1.0])])
def test_a_trainer_json_value_of_the_wrong_kind_is_named(key, value, tmp_path, capsys):
    run = run_folder(tmp_path / "run", trainer_json=json.dumps(TRAINER | {key: value}).encode())
    line = resume(run, tmp_path, capsys)
    assert "trainer.json" in line and key in line


@pytest.mark.parametrize("doc", [{}, {"param_groups": {}}, {"param_groups": [1]},
                                 {"param_groups": [{"lr": 1}]},
                                 {"param_groups": [], "state_extra": []}])
def test_an_optimizer_json_without_param_groups_is_named(doc, tmp_path, capsys):
    run = run_folder(tmp_path / "run", optimizer_json=json.dumps(doc).encode())
    line = resume(run, tmp_path, capsys)
    assert "optimizer.json" in line, line


def test_the_well_formed_files_pass_the_check(tmp_path):
    run = run_folder(tmp_path / "run")
    assert read_trainer_state(run / "checkpoint")["step"] == 3


class One(nn.Module):
    def __init__(self):
        super().__init__()
        self.policy = nn.Linear(3, 2)
        self.gaze = None


@pytest.mark.parametrize("name", ["trainer.json", "optimizer.json"])
@pytest.mark.parametrize("damage", list(DAMAGE))
def test_load_checkpoint_refuses_damaged_json_naming_it(name, damage, tmp_path):
    torch.manual_seed(0)
    m = One()
    opt = torch.optim.AdamW(m.parameters())
    m.policy(torch.randn(4, 3)).sum().backward()
    opt.step()
    ckpt = save_checkpoint(tmp_path, m, opt, {"step": 1})
    path = ckpt / name
    path.write_bytes(DAMAGE[damage][0](path.read_bytes()))
    fresh = One()
    with pytest.raises(CheckpointError, match=name.replace(".", r"\.")):
        load_checkpoint(ckpt, fresh, torch.optim.AdamW(fresh.parameters()))


@pytest.mark.parametrize("data, why", [(b"\xff\xfe{}", "not UTF-8"), (b'{"policy": {', "invalid JSON")])
def test_a_damaged_config_json_of_the_run_is_named(data, why, tmp_path, capsys):
    run = run_folder(tmp_path / "run")
    (run / "config.json").write_bytes(data)
    line = resume(run, tmp_path, capsys)
    assert str(run / "config.json") in line and why in line, line
