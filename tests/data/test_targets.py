import numpy as np

from daa.data.targets import (
    episode_targets,
    fill_gaze,
    first_local_after,
    gaze_cell,
    global_action,
    local_action,
)


def hand_episode(n=8):
    """States whose every entry equals the frame index: s(t) = t, easy to read back."""
    states = np.repeat(np.arange(n, dtype=np.float32)[:, None], 20, axis=1)
    action = np.full(20, 100.0, dtype=np.float32)  # the last frame's target
    return states, action


def test_first_local_after_points_at_the_next_local_frame_or_the_end():
    dual = np.array([0, 0, 1, 1, 0, 0, 1, 0])
    assert first_local_after(dual).tolist() == [2, 2, 3, 6, 6, 6, 8, 8]


def test_global_action_stops_at_the_first_local_frame_inclusive():
    states, action = hand_episode()
    dual = np.array([0, 0, 0, 0, 1, 1, 0, 0])
    traj, mask = global_action(states, dual, action, horizon=5)
    # frame 0: s1, s2, s3, s4 (first local), then masked
    assert mask[0].tolist() == [True, True, True, True, False]
    assert traj[0, :4, 0].tolist() == [1, 2, 3, 4]
    assert traj[0, 4, 0] == 4  # masked steps repeat the last valid state
    # frame 3: the next frame is local -> one valid step
    assert mask[3].tolist() == [True, False, False, False, False]
    assert traj[3, 0, 0] == 4


def test_global_action_beyond_the_episode_end_uses_the_last_action_then_masks():
    states, action = hand_episode()
    dual = np.zeros(8, dtype=np.int64)
    traj, mask = global_action(states, dual, action, horizon=4)
    assert mask[5].tolist() == [True, True, True, False]
    assert traj[5, :3, 0].tolist() == [6, 7, 100]
    assert mask[7].tolist() == [True, False, False, False]
    assert traj[7, 0, 0] == 100


def test_global_action_horizon_truncates_long_reaches():
    states, action = hand_episode(30)
    traj, mask = global_action(states, np.zeros(30), action, horizon=20)
    assert mask[0].all()
    assert traj[0, :, 0].tolist() == list(range(1, 21))


def test_local_action_is_the_next_state_minus_the_current():
    states, action = hand_episode()
    delta = local_action(states, action)
    assert np.allclose(delta[:-1], 1.0)
    assert np.allclose(delta[-1], 100.0 - 7.0)


def test_gaze_cell_is_row_major_on_the_18_by_32_grid_and_flags_lost_gaze():
    cell, valid = gaze_cell(np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5], [np.nan, 0.2]]))
    assert cell.tolist() == [0, 17 * 32 + 31, 9 * 32 + 16, 0]
    assert valid.tolist() == [True, True, True, False]


def test_fill_gaze_carries_the_last_valid_sample_and_falls_back_to_the_left_eye():
    g = np.array(
        [
            [np.nan, np.nan, np.nan, np.nan],
            [0.2, 0.3, 0.1, 0.3],
            [np.nan, np.nan, 0.4, 0.4],
            [0.6, 0.6, np.nan, np.nan],
        ],
        dtype=np.float32,
    )
    f = fill_gaze(g)
    assert np.allclose(f[0], [0.2, 0.3, 0.1, 0.3])  # before the first valid: the next one
    assert np.allclose(f[2], [0.2, 0.3, 0.4, 0.4])
    assert np.allclose(f[3], [0.6, 0.6, 0.4, 0.4])
    assert np.allclose(fill_gaze(np.full((2, 4), np.nan)), 0.5)


def test_episode_targets_have_the_policy_loss_keys_and_shapes():
    states, action = hand_episode()
    gaze = np.full((8, 4), 0.5, dtype=np.float32)
    t = episode_targets(states, np.zeros(8), gaze, action)
    assert t["global"].shape == (8, 20, 20) and t["global_mask"].shape == (8, 20)
    assert t["goal"].shape == (8, 20) and np.all(t["goal"] == 7)
    assert t["local"].shape == (8, 20) and t["dual_action"].dtype == np.int64
    assert t["gaze_valid"].all()
