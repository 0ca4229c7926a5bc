"""Train on a labelled fraction, label the rest into a new dataset, score, run online.

One tiny synthetic dataset and one short training run are shared by the module's tests.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from daa.annotate.checkpoint import load_annotator
from daa.annotate.evaluate import evaluate_annotator, plot_episodes
from daa.annotate.online import AnnotatorModeSource
from daa.annotate.predict import annotate_dataset, episode_logits, frames_to_sample
from daa.annotate.train import train_annotator
from daa.cli import main
from daa.config import AnnotatorTrainConfig, annotator_preset
from daa.data.reader import DaaDataset
from daa.data.schema import DUAL_ACTION, GAZE, IMAGE_LEFT, Schema
from daa.data.synthetic import write_sample_dataset
from daa.data.validate import validate_dataset
from daa.data.views import dataset_fingerprint
from daa.errors import CheckpointError, DatasetError
from daa.eval.controller import ModeSource

EPISODES = 5


def train_cfg(**kw) -> AnnotatorTrainConfig:
    base = dict(label_frac=0.4, steps=3, batch_episodes=2, warmup_frac=0.3, checkpoint_every=2)
    return AnnotatorTrainConfig(**(base | kw))


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: on a busy 2-core machine, two threads spin against each other."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path, Path]:
    root = tmp_path_factory.mktemp("annotate")
    data = write_sample_dataset(root / "data", episodes=EPISODES, length=14,
                                schema=Schema(image_height=48, image_width=80, image_kind="image"))
    ckpt = train_annotator(data, root / "ckpt", annotator_preset("tiny"), train_cfg(),
                           views_dir=root / "views", device="cpu", progress=False)
    return data, ckpt, root


def test_training_writes_a_checkpoint_that_records_the_labelled_episodes(trained):
    data, ckpt, _ = trained
    meta = json.loads((ckpt / "annotator.json").read_text())
    assert meta["step"] == 3
    assert len(meta["labelled_episodes"]) == 2
    assert sorted(meta["labelled_episodes"] + meta["unlabelled_episodes"]) == list(range(EPISODES))
    model, _ = load_annotator(ckpt)
    assert model.cfg == annotator_preset("tiny")


def test_resumed_training_ends_with_the_weights_of_an_uninterrupted_run(trained, tmp_path):
    data, ckpt, root = trained
    cfg = annotator_preset("tiny")
    train_annotator(data, tmp_path / "a", cfg, train_cfg(steps=2), root / "views", "cpu", progress=False)
    train_annotator(data, tmp_path / "a", cfg, train_cfg(steps=3), root / "views", "cpu", progress=False)
    resumed, _ = load_annotator(tmp_path / "a")
    straight, _ = load_annotator(ckpt)
    for (k, a), b in zip(resumed.state_dict().items(), straight.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, msg=k)
    steps = [json.loads(x)["step"] for x in (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3]


def test_resuming_with_another_label_fraction_is_refused(trained, tmp_path):
    data, _, root = trained
    cfg = annotator_preset("tiny")
    train_annotator(data, tmp_path / "b", cfg, train_cfg(steps=2), root / "views", "cpu", progress=False)
    with pytest.raises(CheckpointError, match="label_frac"):
        train_annotator(data, tmp_path / "b", cfg, train_cfg(steps=3, label_frac=0.8),
                        root / "views", "cpu", progress=False)


def test_annotated_dataset_keeps_human_labels_records_provenance_and_validates(trained):
    data, ckpt, root = trained
    before = dataset_fingerprint(data)
    out = root / "annotated"
    summary = annotate_dataset(ckpt, data, out, device="cpu", progress=False)
    assert dataset_fingerprint(data) == before
    assert (summary["human"], summary["predicted"]) == (2, 3)
    assert validate_dataset(out) == []
    human = set(json.loads((ckpt / "annotator.json").read_text())["labelled_episodes"])
    with DaaDataset(data) as src, DaaDataset(out) as dst:
        assert dst.num_episodes == src.num_episodes
        for ep in range(src.num_episodes):
            extra = dst.episode_meta(ep).extra
            assert extra["labels"] == ("human" if ep in human else "predicted")
            a, b = src.numeric(ep), dst.numeric(ep)
            np.testing.assert_array_equal(a["observation.state"], b["observation.state"])
            if ep in human:
                np.testing.assert_array_equal(a[DUAL_ACTION], b[DUAL_ACTION])
    again = annotate_dataset(ckpt, data, out, device="cpu", progress=False)
    assert again["skipped"] == EPISODES and again["predicted"] == 0


def test_predicted_labels_follow_the_model_on_decoded_frames(trained):
    data, ckpt, root = trained
    model, meta = load_annotator(ckpt)
    ep = meta["unlabelled_episodes"][0]
    with DaaDataset(data) as src, DaaDataset(root / "annotated") as dst:
        frames = src.episode(ep)
        logits = episode_logits(model, frames_to_sample(model, frames[IMAGE_LEFT], frames[GAZE]))
        np.testing.assert_array_equal(dst.numeric(ep)[DUAL_ACTION].reshape(-1), (logits >= 0).astype(int))


def test_annotating_into_another_datasets_annotation_is_refused(trained, tmp_path):
    data, ckpt, _ = trained
    other = write_sample_dataset(tmp_path / "other", episodes=2, length=9,
                                 schema=Schema(image_height=48, image_width=80, image_kind="image"))
    with pytest.raises(DatasetError, match="not an annotation of this dataset"):
        annotate_dataset(ckpt, data, other, device="cpu", progress=False)


def test_evaluation_scores_the_unlabelled_episodes_in_both_modes_and_plots(trained, tmp_path):
    data, ckpt, root = trained
    result = evaluate_annotator(ckpt, data, views_dir=root / "views", device="cpu", progress=False)
    meta = json.loads((ckpt / "annotator.json").read_text())
    assert result["episodes"] == meta["unlabelled_episodes"]
    assert result["overlap_with_training"] == []
    for mode in ("offline", "causal"):
        s = result["scores"][mode]
        assert s["episodes"] == 3
    png = plot_episodes(result, tmp_path / "labels.png", n=2)
    assert png.stat().st_size > 1000


def test_mode_source_streams_the_causal_predictions(trained):
    data, ckpt, _ = trained
    source = AnnotatorModeSource.from_checkpoint(ckpt, device="cpu")
    assert isinstance(source, ModeSource)
    with DaaDataset(data) as ds:
        frames = ds.episode(1)
    logits = episode_logits(source.model, frames_to_sample(source.model, frames[IMAGE_LEFT],
                                                            frames[GAZE]), "causal")
    for _ in range(2):  # reset starts a new episode
        source.reset()
        probs = [source.step({IMAGE_LEFT: frames[IMAGE_LEFT][t], GAZE: frames[GAZE][t]})
                 for t in range(len(logits))]
        np.testing.assert_allclose(probs, 1 / (1 + np.exp(-logits)), atol=1e-4)


def test_cli_reports_a_missing_checkpoint_in_one_line(trained, tmp_path, capsys):
    data, _, _ = trained
    rc = main(["annotate", "--model", str(tmp_path / "nope"), "--data", str(data),
               "--out", str(tmp_path / "o")])
    ours = [x for x in capsys.readouterr().err.splitlines() if x.startswith("daa:")]
    assert rc == 1 and len(ours) == 1 and "checkpoint folder not found" in ours[0]


def test_cli_eval_prints_scores_and_writes_files(trained, tmp_path, capsys):
    data, ckpt, root = trained
    rc = main(["annotate-eval", "--model", str(ckpt), "--data", str(data), "--out", str(tmp_path),
               "--views-dir", str(root / "views"), "--device", "cpu", "--plot", "1"])
    assert rc == 0
    assert "switch MAE" in capsys.readouterr().out
    assert (tmp_path / "scores.json").is_file() and (tmp_path / "labels.png").is_file()


def test_training_clips_are_augmented_reproducibly_and_evaluation_clips_are_not(trained):
    from daa.annotate.sequences import EpisodeSequences, view_settings
    from daa.data.views import view_dir

    data, _, root = trained
    cfg = annotator_preset("tiny")
    store = view_dir(data, view_settings(cfg), root / "views")

    def fovea(**kw):
        return EpisodeSequences(store, [0], cfg, jitter=0.0, seed=3, **kw)[0]["fovea"]

    plain, aug = fovea(), fovea(color=0.3, lighting=0.3)
    assert plain.shape == aug.shape and not torch.equal(plain, aug)
    assert torch.equal(aug, fovea(color=0.3, lighting=0.3))
    assert torch.equal(fovea(train=False), fovea(train=False, color=0.3, lighting=0.3))


def _write_visible_switch(root, episodes: int, length: int, schema: Schema) -> Path:
    """Episodes whose label the images show and the clock cannot: a red square slides from
    a corner to the image centre and arrives at a random frame, where a yellow one joins it
    (as a gripper enters the fovea); local from its arrival on."""
    from daa.data.schema import IMAGE_RIGHT, EpisodeMeta
    from daa.data.synthetic import make_episode, sample_calibration
    from daa.data.writer import DatasetWriter

    rng = np.random.default_rng(0)
    h, w = schema.image_height, schema.image_width
    r = max(2, h // 10)
    with DatasetWriter(root, schema, sample_calibration(schema)) as writer:
        for ep in range(episodes):
            frames = make_episode(schema, length, rng)
            arrive = int(rng.integers(length // 5, 4 * length // 5))
            start = np.array([rng.choice([0.1, 0.9]) * w, rng.choice([0.15, 0.85]) * h])
            img = np.empty((length, h, w, 3), np.uint8)
            img[:] = (40, 120, 50)
            for t in range(length):
                x, y = (start + (np.array([w / 2, h / 2]) - start) * min(1.0, t / arrive)).astype(int)
                img[t, y - r : y + r, x - r : x + r] = (220, 30, 30)
                if t >= arrive:  # the "gripper" enters the fovea
                    img[t, y - r : y + r, x + r : x + 2 * r] = (240, 220, 40)
                frames[GAZE][t] = (x / w, y / h, x / w, y / h)
            frames[IMAGE_LEFT], frames[IMAGE_RIGHT] = img, img.copy()
            frames[DUAL_ACTION] = (np.arange(length) >= arrive).astype(np.int64)[:, None]
            writer.write_episode(frames, "task", EpisodeMeta(task_group="grasp", seed=ep))
    return Path(root)


def test_a_trained_annotator_beats_the_clock_on_unlabelled_episodes(tmp_path):
    """What an annotator is for: labels the images show, better than the median switch time
    of the labelled episodes (measured: accuracy 1.0 in both modes against the clock's
    0.84, at training seeds 0-3 alike; a broken fovea, gaze or label alignment falls to it)."""
    data = _write_visible_switch(tmp_path / "data", 12, 20, Schema(image_height=48, image_width=80,
                                                                 image_kind="image"))
    cfg = AnnotatorTrainConfig(label_frac=0.5, steps=80, batch_episodes=4, checkpoint_every=1000,
                               seed=0)
    ckpt = train_annotator(data, tmp_path / "ckpt", annotator_preset("tiny"), cfg,
                           views_dir=tmp_path / "views", device="cpu", progress=False)
    result = evaluate_annotator(ckpt, data, views_dir=tmp_path / "views", device="cpu", progress=False)
    clock = result["time_baseline"]["accuracy"]
    assert clock < 0.9  # the clock alone cannot do it
    assert result["scores"]["causal"]["accuracy"] > clock + 0.05, (result["scores"], clock)
    assert result["scores"]["offline"]["accuracy"] > clock + 0.05, (result["scores"], clock)
