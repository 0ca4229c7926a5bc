import json
import shutil

import numpy as np
import pytest
import torch

from daa.cli import main
from daa.config import PRETRAINED_VISION
from daa.data.normalize import Normalizer
from daa.errors import ConfigError, DatasetError, TrainingError, UnknownNameError
from daa.train import train
from daa.train.metrics import read_metrics
from daa.train.modules import TrainModule

QUIET = {"progress": False, "tensorboard": False}


def losses(run, kind="train"):
    return [(r["step"], r["loss"]) for r in read_metrics(run) if r["kind"] == kind]


def test_tiny_overfits_a_few_episodes(make_config, dataset, tmp_path):
    cfg = make_config("train.val_frac=0.0", "data.color_jitter=0.0", "data.lighting_jitter=0.0")
    result = train(cfg, dataset, tmp_path / "run", "all", epochs=3, **QUIET)
    got = losses(tmp_path / "run")
    per_epoch = len(got) // 3
    first = np.mean([loss["total"] for _, loss in got[:per_epoch]])
    last = np.mean([loss["total"] for _, loss in got[-per_epoch:]])
    gaze_last = np.mean([loss["gaze"] for _, loss in got[-per_epoch:]])
    assert result.stopped == "done" and result.steps == len(got)
    assert last < 0.5 * first, (first, last)
    assert gaze_last < 1.0  # ln(48 cells) = 3.9 at chance
    run = tmp_path / "run"
    for name in ("config.json", "normalizer.safetensors", "metrics.jsonl", "curves.png", "run.json"):
        assert (run / name).is_file(), name
    assert json.loads((run / "run.json").read_text())["steps"] == result.steps
    from daa.data.facts import run_facts, training_facts

    assert run_facts(run) == training_facts(dataset)  # evaluation needs no --data for its size


def test_resumed_run_logs_the_same_losses_as_an_uninterrupted_one(make_config, dataset, tmp_path):
    cfg = make_config("train.checkpoint_every=2")
    whole = train(cfg, dataset, tmp_path / "whole", "all", epochs=2, **QUIET)
    part = train(cfg, dataset, tmp_path / "split", "all", epochs=2, max_steps=5, **QUIET)
    assert part.stopped == "max_steps" and part.steps == 5
    # a crash after the checkpoint leaves extra records; the resume drops them
    with open(tmp_path / "split" / "metrics.jsonl", "a") as f:
        f.write(json.dumps({"kind": "train", "step": 6, "loss": {"total": -1.0}}) + "\n")
    resumed = train(cfg, dataset, tmp_path / "split", "all", epochs=2, resume=True, **QUIET)
    assert resumed.steps == whole.steps
    assert losses(tmp_path / "split") == losses(tmp_path / "whole")
    assert losses(tmp_path / "split", "val") == losses(tmp_path / "whole", "val")


def test_resuming_a_finished_run_keeps_the_record_of_its_training(make_config, dataset, tmp_path):
    cfg = make_config()
    done = train(cfg, dataset, tmp_path / "run", "policy", epochs=1, **QUIET)
    before = (tmp_path / "run" / "run.json").read_text()
    again = train(cfg, dataset, tmp_path / "run", "policy", epochs=1, resume=True, **QUIET)
    assert (tmp_path / "run" / "run.json").read_text() == before  # no empty losses, no 0 samples/s
    assert again == done and again.train_loss and again.samples_per_s > 0


def test_non_finite_loss_stops_with_a_clear_message_and_keeps_the_checkpoint(make_config, dataset, tmp_path, monkeypatch):
    cfg = make_config()
    run = tmp_path / "run"
    train(cfg, dataset, run, "policy", max_steps=2, **QUIET)
    before = (run / "checkpoint" / "policy.safetensors").read_bytes()
    forward = TrainModule.forward

    def poisoned(self, batch):
        out = forward(self, batch)
        out["total"] = out["total"] * torch.tensor(float("nan"))
        return out

    monkeypatch.setattr(TrainModule, "forward", poisoned)
    with pytest.raises(TrainingError, match=r"non-finite loss at step 2 .*last good checkpoint: .*checkpoint"):
        train(cfg, dataset, run, "policy", resume=True, **QUIET)
    assert json.loads((run / "checkpoint" / "trainer.json").read_text())["step"] == 2
    assert (run / "checkpoint" / "policy.safetensors").read_bytes() == before


def test_task_group_filter_trains_a_task_specific_model(make_config, dataset, tmp_path):
    cfg = make_config("train.val_frac=0.0")
    result = train(cfg, dataset, tmp_path / "run", "gaze", task_groups=["grasp"], max_steps=1, **QUIET)
    state = json.loads((tmp_path / "run" / "checkpoint" / "trainer.json").read_text())
    assert result.parts == ("gaze",) and state["train_episodes"] == [0, 1]
    assert not (tmp_path / "run" / "checkpoint" / "policy.safetensors").exists()


def test_bad_inputs_give_typed_errors_naming_the_fault(make_config, dataset, tmp_path):
    cfg = make_config()
    with pytest.raises(DatasetError, match="nowhere"):
        train(cfg, tmp_path / "nowhere", tmp_path / "a", **QUIET)
    with pytest.raises(UnknownNameError, match="legs"):
        train(cfg, dataset, tmp_path / "b", "legs", **QUIET)
    with pytest.raises(TrainingError, match="nothing to resume"):
        train(cfg, dataset, tmp_path / "c", resume=True, **QUIET)
    with pytest.raises(DatasetError, match="no episode with task"):
        train(cfg, dataset, tmp_path / "d", tasks=["fold the towel"], **QUIET)
    with pytest.raises(TrainingError, match="fewer than one batch"):
        train(make_config("train.batch_size=64"), dataset, tmp_path / "e", **QUIET)


def test_an_existing_run_is_not_overwritten_without_resume(make_config, dataset, tmp_path):
    cfg = make_config()
    train(cfg, dataset, tmp_path / "run", "gaze", max_steps=1, **QUIET)
    with pytest.raises(TrainingError, match="--resume"):
        train(cfg, dataset, tmp_path / "run", "gaze", max_steps=1, **QUIET)


def test_cli_reports_a_missing_dataset_in_one_line(tmp_path, capsys):
    rc = main(["train", "all", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    ours = [line for line in err.splitlines() if line.startswith("daa:")]
    assert rc == 1 and len(ours) == 1 and "missing" in ours[0] and "Traceback" not in err


def test_cli_trains_and_resumes(dataset, tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "policy", "--config", "tiny", "--data", str(dataset), "--out", str(run),
            "--no-progress"]
    for item in ("language.encoder=hash", "language.dim=32", "fovea.size=32", "train.batch_size=4"):
        args += ["--set", item]
    assert main(args + ["--train-steps", "1"]) == 0
    assert json.loads([x for x in capsys.readouterr().out.splitlines() if x.startswith("{")][-1])["steps"] == 1
    assert main(args + ["--train-steps", "2", "--resume"]) == 0
    assert json.loads([x for x in capsys.readouterr().out.splitlines() if x.startswith("{")][-1])["steps"] == 2
    shutil.rmtree(run)


def test_cli_views_builds_the_store_train_then_reuses(dataset, tmp_path, capsys):
    args = ["views", "--data", str(dataset), "--views-dir", str(tmp_path / "v"), "--set", "fovea.size=32"]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    out = json.loads([x for x in lines if x.startswith("{")][-1])
    assert lines[-1].startswith("daa views: done in ") and "4 episodes" in lines[-1]  # a log's closing line
    assert out["episodes"] == 4 and (tmp_path / "v").is_dir()
    assert out["views"].startswith(str(tmp_path / "v"))


def test_validation_reports_the_share_of_recorded_gaze_inside_the_predicted_fovea():
    from types import SimpleNamespace

    from daa.config import GazeConfig
    from daa.geometry import cell_center

    cfg = GazeConfig(grid_rows=18, grid_cols=32)
    owner = SimpleNamespace(gaze=SimpleNamespace(cfg=cfg), fovea_side=0.2)
    logits = torch.full((3, 18 * 32), -30.0)
    logits[:, 100] = 30.0  # every frame looks at cell 100
    centre = cell_center(torch.tensor([100]), 18, 32)[0]
    gaze = torch.stack([centre, centre + torch.tensor([0.09, 0.0]), centre + torch.tensor([0.11, 0.0])])
    batch = {"gaze_xy": gaze, "gaze_valid": torch.tensor([True, True, True]),
             "global_image": torch.zeros(3, 3, 144, 256)}
    share = TrainModule._in_fovea(owner, logits, batch)
    assert share.item() == pytest.approx(2 / 3)  # the fovea's half side is 0.1 of the width
    batch["gaze_valid"] = torch.tensor([True, True, False])
    assert TrainModule._in_fovea(owner, logits, batch).item() == pytest.approx(1.0)


def test_a_run_initialised_from_another_starts_from_its_weights(make_config, dataset, tmp_path):
    from daa.errors import CheckpointError
    from daa.train.checkpoint import read_tensors

    def weights(run):  # the parameters (a training step moves batch-norm statistics anyway)
        return {k: v for k, v in read_tensors(run / "checkpoint" / "policy.safetensors").items()
                if "running_" not in k and "num_batches" not in k}

    train(make_config(), dataset, tmp_path / "base", "policy", epochs=1, **QUIET)
    still = ("train.lr=1e-9", "train.lr_min=0")  # one step that moves no weight measurably
    other_split = "train.seed=1"  # other training frames: other statistics, if fitted anew
    train(make_config(*still, other_split, f"train.init_from={tmp_path / 'base'}"), dataset,
          tmp_path / "tuned", "policy", epochs=1, max_steps=1, **QUIET)
    train(make_config(*still, other_split), dataset, tmp_path / "fresh", "policy", epochs=1, max_steps=1, **QUIET)
    base, tuned, fresh = weights(tmp_path / "base"), weights(tmp_path / "tuned"), weights(tmp_path / "fresh")
    assert all(torch.allclose(tuned[k], base[k], atol=1e-6) for k in base)
    assert not all(torch.allclose(fresh[k], base[k], atol=1e-6) for k in base)
    # the weights keep the units they were learnt in: the source run's normaliser
    stats = {run: Normalizer.load(tmp_path / run) for run in ("base", "tuned", "fresh")}
    assert stats["tuned"].same_states(stats["base"]) and not stats["fresh"].same_states(stats["base"])
    np.testing.assert_array_equal(stats["tuned"].delta_std, stats["base"].delta_std)
    with pytest.raises(ConfigError, match="covers 1 local steps"):
        train(make_config("policy.local_chunk=4", f"train.init_from={tmp_path / 'base'}"), dataset,
              tmp_path / "chunked", "policy", epochs=1, max_steps=1, **QUIET)

    with pytest.raises(CheckpointError, match="no trained gaze"):  # the base trained no gaze
        train(make_config(f"train.init_from={tmp_path / 'base'}"), dataset, tmp_path / "g", "gaze",
              epochs=1, max_steps=1, **QUIET)
    with pytest.raises(CheckpointError, match="same architecture"):
        train(make_config("policy.width=32", f"train.init_from={tmp_path / 'base'}"), dataset,
              tmp_path / "wide", "policy", epochs=1, max_steps=1, **QUIET)


def test_cached_frozen_vision_trains_as_the_live_backbone_does(make_config, dataset, tmp_path):
    frozen = (*PRETRAINED_VISION, "data.fovea_jitter=0.0", "data.color_jitter=0.0",
              "data.lighting_jitter=0.0")
    live = train(make_config(*frozen), dataset, tmp_path / "live", "policy", epochs=2, **QUIET)
    cached = train(make_config(*frozen, "train.vision_cache=true"), dataset, tmp_path / "cached",
                   "policy", epochs=2, **QUIET)
    assert cached.steps == live.steps > 0
    for kind in ("train", "val"):
        got, want = losses(tmp_path / "cached", kind), losses(tmp_path / "live", kind)
        assert [s for s, _ in got] == [s for s, _ in want]
        for (_, a), (_, b) in zip(got, want, strict=True):
            assert a == pytest.approx(b, rel=1e-4, abs=1e-5), kind


@pytest.mark.parametrize("setting, match", [(("data.fovea_jitter=0.0",), "frozen"),
                                            (PRETRAINED_VISION, "fovea_jitter")])
def test_vision_cache_refuses_what_would_make_its_maps_stale(make_config, dataset, tmp_path, setting, match):
    cfg = make_config(*setting, "train.vision_cache=true")
    with pytest.raises(ConfigError, match=match):
        train(cfg, dataset, tmp_path / "run", "policy", epochs=1, **QUIET)
