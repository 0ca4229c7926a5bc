"""Fixations and the gaze's lead over the hand, against hand-made sequences."""

import numpy as np

from daa.data.gaze_stats import fixations, gaze_lead


def test_fixations_split_at_saccades_and_at_a_lost_gaze():
    xy = np.array([[0.5, 0.5], [0.51, 0.5], [0.52, 0.49],  # one fixation
                   [0.8, 0.2], [0.8, 0.21],                 # a saccade, a second
                   [np.nan, np.nan],                         # lost: ends it, counts nowhere
                   [0.8, 0.21], [0.1, 0.1]])
    assert fixations(xy, np.array([0.05, 0.05])) == [(0, 3), (3, 2), (6, 1), (7, 1)]
    assert fixations(np.full((3, 2), np.nan), np.array([0.05, 0.05])) == []


def test_the_lead_is_the_shift_that_brings_the_hand_under_the_gaze():
    t = np.arange(40, dtype=float)
    gaze = np.stack([10 * t, 5 * t], axis=1)
    hand = np.stack([gaze[np.clip(t.astype(int) - 4, 0, None)],  # the acting hand: 4 steps behind
                     np.full((40, 2), 1e4)], axis=1)             # the other hand: far away
    k, d = gaze_lead(gaze, hand, max_lag=10)
    assert k == 4 and d == 0.0
    k, d = gaze_lead(gaze, hand, max_lag=2)  # beyond the search: the nearest shift it has
    assert k == 2 and d > 0
