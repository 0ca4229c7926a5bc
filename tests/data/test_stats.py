"""Statistics: LeRobot's shapes, exact image quantiles, NaN-aware merging."""

from __future__ import annotations

import numpy as np

from daa.data import stats


def test_image_stats_are_per_channel_in_unit_range_with_exact_quantiles():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (5, 40, 60, 3), dtype=np.uint8)
    s = stats.feature_stats(frames, is_image=True)
    ref = frames.reshape(-1, 3) / 255.0
    for name, q in stats.QUANTILES.items():
        assert s[name].shape == (3, 1, 1)
        np.testing.assert_allclose(s[name].ravel(), np.quantile(ref, q, axis=0), atol=1e-12)
    np.testing.assert_allclose(s["mean"].ravel(), ref.mean(0))
    assert s["count"].tolist() == [5]


def test_merging_episode_stats_matches_stats_of_the_concatenation():
    rng = np.random.default_rng(1)
    parts = [rng.normal(size=(n, 4)) for n in (3, 10, 1)]
    merged = stats.aggregate([stats.feature_stats(p) for p in parts])
    whole = np.concatenate(parts)
    np.testing.assert_allclose(merged["mean"], whole.mean(0))
    np.testing.assert_allclose(merged["std"], whole.std(0))
    np.testing.assert_allclose(merged["min"], whole.min(0))
    np.testing.assert_allclose(merged["max"], whole.max(0))
    assert merged["count"].tolist() == [14]


def test_nan_samples_and_all_nan_episodes_do_not_poison_the_stats():
    a = np.array([[0.2, np.nan], [0.4, 0.5], [np.nan, 0.7]])
    b = np.full((4, 2), np.nan)  # the tracker lost the eye for a whole episode
    merged = stats.aggregate([stats.feature_stats(a), stats.feature_stats(b)])
    np.testing.assert_allclose(merged["mean"], [0.3, 0.6])
    np.testing.assert_allclose(merged["min"], [0.2, 0.5])
    assert merged["count"].tolist() == [7] and merged["valid"].tolist() == [2, 2]
    out = stats.to_json({"gaze": stats.feature_stats(b)})
    assert out["gaze"]["mean"] == [0.0, 0.0]  # JSON has no NaN; no valid sample -> 0


def test_a_resumed_writer_weighs_image_statistics_as_one_that_wrote_every_episode(tmp_path):
    """The episodes-table rows keep no pixel counts: read back, each episode's camera
    statistics must get the weight the writer gave them, or a resume (and a merge) changes
    the dataset's image statistics."""
    import json

    from daa.data.schema import EpisodeMeta, Schema
    from daa.data.synthetic import make_episode
    from daa.data.writer import DatasetWriter

    schema = Schema(image_height=32, image_width=48, depth=True)
    rng = np.random.default_rng(0)
    episodes = [make_episode(schema, n, rng) for n in (5, 30, 12)]  # lengths below and above 16
    for root, parts in ((tmp_path / "one", [episodes]), (tmp_path / "resumed", [episodes[:2], episodes[2:]])):
        for part in parts:
            with DatasetWriter(root, schema) as w:
                for frames in part:
                    w.write_episode(frames, "t", EpisodeMeta(task_group="grasp"))
    one, resumed = (json.loads((tmp_path / n / "meta" / "stats.json").read_text()) for n in ("one", "resumed"))
    assert resumed == one
    assert stats.image_weight(30, 32, 48) == 16 * 32 * 48 and stats.image_weight(5, 320, 640) == 5 * 80 * 160  # every 4th pixel
