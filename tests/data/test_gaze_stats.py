"""Fixations and the gaze's lead over the hand, against hand-made sequences."""

import numpy as np

from daa.data.gaze_stats import fixations, hand_arrivals


def test_fixations_split_at_saccades_and_at_a_lost_gaze():
    xy = np.array([[0.5, 0.5], [0.51, 0.5], [0.52, 0.49],  # one fixation
                   [0.8, 0.2], [0.8, 0.21],                 # a saccade, a second
                   [np.nan, np.nan],                         # lost: ends it, counts nowhere
                   [0.8, 0.21], [0.1, 0.1]])
    assert fixations(xy, np.array([0.05, 0.05])) == [(0, 3), (3, 2), (6, 1), (7, 1)]
    assert fixations(np.full((3, 2), np.nan), np.array([0.05, 0.05])) == []


def test_the_lead_is_how_long_the_eyes_were_there_before_the_hand():
    T = 10
    inside = np.zeros((3, T), bool)
    inside[0, 6:] = True   # fixation 0 starts at 2, the hand arrives at 6: 4 frames of lead
    inside[1, 3:7] = True  # fixation 1 starts at 5, the hand was there from 3: it led by 2
    # fixation 2 (from 8) is never reached: it counts nowhere
    assert hand_arrivals([(2, 3), (5, 3), (8, 2)], inside, max_lag=5) == [4, -2]
    assert hand_arrivals([(2, 3)], inside[:1], max_lag=3) == []  # beyond the window
