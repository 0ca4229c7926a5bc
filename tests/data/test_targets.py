import numpy as np

from daa.data.targets import (
    episode_targets,
    fill_gaze,
    first_local_after,
    gaze_cell,
    global_action,
    global_offset_std,
    last_global_step,
    local_action,
    local_chunk,
)


def hand_episode(n=8):
    """s(t) = t and a(t) = 100 + t in every entry, easy to read back."""
    states = np.repeat(np.arange(n, dtype=np.float32)[:, None], 20, axis=1)
    actions = states + 100.0
    return states, actions


def test_first_local_after_points_at_the_next_local_frame_or_the_end():
    dual = np.array([0, 0, 1, 1, 0, 0, 1, 0])
    assert first_local_after(dual).tolist() == [2, 2, 3, 6, 6, 6, 8, 8]


def test_global_action_is_the_commands_until_the_frame_before_the_first_local_one():
    states, actions = hand_episode()
    dual = np.array([0, 0, 0, 0, 1, 1, 0, 0])
    traj, mask = global_action(actions, dual, horizon=5)
    # frame 0: a0..a3 are executed in global mode; at frame 4 the controller goes local
    assert mask[0].tolist() == [True, True, True, True, False]
    assert traj[0, :4, 0].tolist() == [100, 101, 102, 103]
    assert traj[0, 4, 0] == 103  # masked steps repeat the last valid command
    # frame 3: the next frame is local -> only its own command
    assert mask[3].tolist() == [True, False, False, False, False]
    assert traj[3, 0, 0] == 103


def test_global_action_stops_at_the_episode_end():
    states, actions = hand_episode()
    traj, mask = global_action(actions, np.zeros(8, dtype=np.int64), horizon=4)
    assert mask[5].tolist() == [True, True, True, False]
    assert traj[5, :3, 0].tolist() == [105, 106, 107]
    assert mask[7].tolist() == [True, False, False, False]
    assert traj[7, 0, 0] == 107


def test_global_action_horizon_truncates_long_reaches():
    states, actions = hand_episode(30)
    traj, mask = global_action(actions, np.zeros(30), horizon=20)
    assert mask[0].all()
    assert traj[0, :, 0].tolist() == list(range(100, 120))


def test_local_action_is_the_command_minus_the_current_state():
    states, actions = hand_episode()
    assert np.allclose(local_action(states, actions), 100.0)


def test_local_chunk_is_each_later_command_minus_the_current_state_holding_at_the_end():
    states, actions = hand_episode()
    chunk = local_chunk(states, actions, 3)
    assert chunk.shape == (8, 3, 20)
    assert chunk[0, :, 0].tolist() == [100, 101, 102]  # a(0), a(1), a(2) minus s(0) = 0
    assert chunk[6, :, 0].tolist() == [100, 101, 101]  # a(6), a(7), then a(7) again, minus s(6)
    assert np.array_equal(chunk[:, 0], local_action(states, actions))
    assert "local_chunk" not in episode_targets(states, actions, np.zeros(8), np.zeros((8, 4)))
    t = episode_targets(states, actions, np.zeros(8), np.zeros((8, 4)), chunk=3)
    assert np.array_equal(t["local_chunk"], chunk)


def test_global_offset_spread_is_per_step_and_never_shrinks_with_the_step():
    rng = np.random.default_rng(0)
    n = 400
    step = rng.uniform(0.0, 0.002, (n, 20))  # each command a random step past the last
    actions = np.cumsum(step, axis=0).astype(np.float32)
    states = np.vstack([np.zeros((1, 20)), actions[:-1]]).astype(np.float32)  # the arm reaches it
    dual = np.zeros(n, np.int64)
    dual[::10] = 1  # short global phases: steps past 8 are reached by no frame
    std = global_offset_std(states, actions, np.arange(n), last_global_step(dual), dual, horizon=12,
                            min_frames=5)
    assert std.shape == (12, 20)
    assert (np.diff(std, axis=0) >= 0).all()  # never smaller than an earlier step's
    assert np.allclose(std[9:], std[8])  # unreached steps repeat the last reached one
    assert std[0, 0] < std[8, 0]


def test_targets_keep_a_squeeze_the_measured_state_never_shows():
    """A gripper commanded shut (0) on an object that stops it at 0.4: the target is 0."""
    states, actions = hand_episode(4)
    states[:, 9], actions[:, 9] = 0.4, 0.0
    t = episode_targets(states, actions, np.zeros(4), np.full((4, 4), 0.5))
    assert np.all(t["global"][:, :, 9][t["global_mask"]] == 0.0)
    assert np.allclose(t["local"][:, 9], -0.4)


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
    states, actions = hand_episode()
    gaze = np.full((8, 4), 0.5, dtype=np.float32)
    t = episode_targets(states, actions, np.zeros(8), gaze)
    assert t["global"].shape == (8, 20, 20) and t["global_mask"].shape == (8, 20)
    assert t["goal"].shape == (8, 20) and np.all(t["goal"] == 107)
    assert t["local"].shape == (8, 20) and t["dual_action"].dtype == np.int64
    assert t["gaze_valid"].all()
