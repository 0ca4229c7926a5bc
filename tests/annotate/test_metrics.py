"""Label scores: accuracy, F1 of the local class, switch-time error, smoothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daa.annotate.metrics import score_labels, smooth_labels, switch_errors, switch_frames


def test_switch_frames_are_the_zero_to_one_transitions_counting_a_local_start():
    assert switch_frames(np.array([1, 1, 0, 0, 1, 1, 0, 1])).tolist() == [0, 4, 7]
    assert switch_frames(np.array([0, 1, 1])).tolist() == [1]
    assert switch_frames(np.array([0, 0, 0])).tolist() == []


def test_switch_error_is_the_distance_to_the_nearest_predicted_switch():
    true = np.array([0, 0, 0, 1, 1, 0, 0, 0, 1, 1])  # switches at 3 and 8
    pred = np.array([0, 0, 0, 0, 0, 1, 1, 0, 0, 1])  # switches at 5 and 9
    assert switch_errors(true, pred).tolist() == [2.0, 1.0]


def test_a_missed_switch_costs_the_episode_length():
    true = np.array([0, 0, 1, 1, 1])
    assert switch_errors(true, np.zeros(5)).tolist() == [5.0]
    assert switch_errors(true, np.ones(5)).tolist() == [2.0]
    assert switch_errors(np.zeros(5), true).tolist() == []


def test_scores_by_hand():
    true = [np.array([0, 0, 1, 1]), np.array([0, 1, 1, 0, 0])]
    pred = [np.array([0, 1, 1, 1]), np.array([0, 0, 1, 0, 0])]
    s = score_labels(true, pred)
    # tp = 2 + 1, fp = 1, fn = 1; correct 3 + 4 of 9
    assert s.accuracy == pytest.approx(7 / 9)
    assert s.precision_local == pytest.approx(3 / 4)
    assert s.recall_local == pytest.approx(3 / 4)
    assert s.f1_local == pytest.approx(6 / 8)
    assert s.switch_mae == pytest.approx((1 + 1) / 2)
    assert (s.true_switches, s.pred_switches, s.frames, s.episodes) == (2, 2, 9, 2)


def test_perfect_prediction_scores_one_and_zero_error():
    true = [np.array([0, 0, 1, 1, 0, 1])]
    s = score_labels(true, true)
    assert (s.accuracy, s.f1_local, s.switch_mae) == (1.0, 1.0, 0.0)


def test_episodes_without_switches_give_nan_switch_error():
    s = score_labels([np.zeros(4)], [np.zeros(4)])
    assert math.isnan(s.switch_mae)
    assert s.f1_local == 1.0


def test_mismatched_lengths_are_refused():
    with pytest.raises(ValueError, match="3 true labels but 4"):
        score_labels([np.zeros(3)], [np.zeros(4)])


def test_smoothing_removes_short_runs_and_keeps_long_ones():
    y = np.array([0, 0, 0, 1, 0, 0, 1, 1, 1, 1, 0, 1, 1, 1])
    assert smooth_labels(y, 2).tolist() == [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1]
    assert smooth_labels(y, 1).tolist() == y.tolist()


def test_clock_baseline_switches_at_the_median_first_local_frame():
    from daa.annotate.evaluate import time_baseline

    assert time_baseline([np.array([0, 0, 1, 1]), np.array([0, 0, 0, 0, 1]), np.array([0, 1])]) == 2
