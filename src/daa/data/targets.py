"""Training targets derived from an episode's numeric arrays (DESIGN.md §3), never stored.

For frame t of an episode of T frames with states s(0..T-1) and commanded targets
a(0..T-1) (the `action` column: the absolute target the demonstrator sent at t):
- global action: the commands a(t) ... a(t+H-1) (H = 20) while the mode stays global,
  i.e. up to the frame before the first local-action frame after t (at that frame the
  controller switches to local action and stops executing the trajectory); entries beyond
  it, or beyond the episode's end, are masked out;
- local action: a(t) - s(t), the reactive delta from the current state; chunked
  (`policy.local_chunk` = K), the deltas a(t+k) - s(t) for k < K, the episode's last
  command repeated past its end (the arm holds);
- goal: the episode's last command a(T-1);
- gaze cell: the cell of the 18x32 grid (row-major) that holds the left gaze.

The paper writes these with measured next states s(t+1) because its position-servoed
arms reach their commands. The simulator's arms do not (the OSC covers about 0.7 of each
commanded step; a gripper commanded shut on nothing measures about 0.36 open), and the
controller sends the predictions as commands, so targets built from measured states teach
a policy that under-travels and never squeezes. Built from the commands, replaying an
episode's own targets through the controller reproduces the recording: the `oracle` agent
(`daa eval --oracle`) checks that invariant.
"""

from __future__ import annotations

import numpy as np

from daa.data.schema import STATE_DIM

GLOBAL_HORIZON = 20
"""Steps of the global-action trajectory (the paper: up to 20 steps ahead)."""
GAZE_GRID = (18, 32)
"""Rows, columns of the gaze predictor's output map (stride 8 on 144x256)."""


def first_local_after(dual: np.ndarray) -> np.ndarray:
    """For each t, the index of the first local-action frame strictly after t, or T if none.

    dual: (T,) 0/1 -> (T,) int64.
    """
    dual = np.asarray(dual).reshape(-1)
    n = len(dual)
    out = np.full(n, n, dtype=np.int64)
    nxt = n
    for t in range(n - 1, -1, -1):
        out[t] = nxt
        if dual[t] == 1:
            nxt = t
    return out


def last_global_step(dual: np.ndarray) -> np.ndarray:
    """For each frame t, the last frame whose command belongs to t's global action.

    dual: (T,) 0/1 -> (T,) int64: the frame before the first local frame after t, or T-1.
    """
    return first_local_after(dual) - 1


def global_action(
    actions: np.ndarray,
    dual: np.ndarray,
    horizon: int = GLOBAL_HORIZON,
    frames: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The global-action trajectory and its mask for the frames `frames` (default: all).

    actions: (T, 20), dual: (T,) -> trajectory (N, horizon, 20) float32, mask (N, horizon)
    bool. Step k (0-based) of frame t is a(t+k), valid while t+k <= last_global_step(t).
    Masked steps repeat the last valid command, so an unmasked loss on them stays finite.
    """
    actions = np.asarray(actions, dtype=np.float32)
    n = len(actions)
    frames = np.arange(n) if frames is None else np.asarray(frames, dtype=np.int64)
    last = last_global_step(dual)[frames]
    absolute = frames[:, None] + np.arange(horizon)[None, :]  # (N, H) index of a(t+k)
    mask = absolute <= last[:, None]
    return actions[np.minimum(absolute, last[:, None])], mask


def local_action(states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """a(t) - s(t) for every frame: (T, 20), (T, 20) -> (T, 20) float32."""
    return (np.asarray(actions, np.float32) - np.asarray(states, np.float32)).astype(np.float32)


def local_chunk(states: np.ndarray, actions: np.ndarray, steps: int,
                frames: np.ndarray | None = None, last: np.ndarray | int | None = None) -> np.ndarray:
    """The chunked local action a(t+k) - s(t), k < `steps`, for the frames `frames`
    (default: all) -> (N, steps, 20) float32. `last` is each frame's episode end (default:
    the end of `actions`), past which the last command repeats."""
    states = np.asarray(states, np.float32)
    actions = np.asarray(actions, np.float32)
    frames = np.arange(len(actions)) if frames is None else np.asarray(frames, np.int64)
    last = len(actions) - 1 if last is None else np.asarray(last, np.int64)
    index = np.minimum(frames[:, None] + np.arange(steps)[None], np.reshape(last, (-1, 1)))
    return (actions[index] - states[frames][:, None]).astype(np.float32)


def global_offset_std(states: np.ndarray, actions: np.ndarray, frames: np.ndarray,
                      last_global: np.ndarray, dual: np.ndarray, horizon: int = GLOBAL_HORIZON,
                      floor: float = 1e-4, min_frames: int = 30) -> np.ndarray:
    """(horizon, 20) std of a(t+k) - s(t) over the valid steps of the global-action frames
    among `frames` (`last_global`, `dual`: per frame of the arrays), floored.

    Never smaller than an earlier step's: few frames reach the far steps (most global
    phases are shorter than the horizon) and those that do are slow ones, whose small
    spread would otherwise weigh a rare step thousands of times over. A step fewer than
    `min_frames` frames reach takes the step before's."""
    frames = np.asarray(frames, np.int64)
    frames = frames[np.asarray(dual).reshape(-1)[frames] == 0]
    out = np.full((horizon, STATE_DIM), floor, np.float64)
    for k in range(horizon):
        ok = frames[frames + k <= np.asarray(last_global)[frames]]
        if len(ok) >= min_frames:
            out[k] = np.maximum((actions[ok + k] - states[ok]).std(0), floor)
        if k > 0:
            out[k] = np.maximum(out[k], out[k - 1])
    return out.astype(np.float32)


def goal(actions: np.ndarray) -> np.ndarray:
    """The episode's last command: (T, 20) -> (20,)."""
    return np.asarray(actions[-1], dtype=np.float32).copy()


def gaze_cell(gaze_xy: np.ndarray, grid: tuple[int, int] = GAZE_GRID) -> tuple[np.ndarray, np.ndarray]:
    """Row-major grid cell of each gaze point and whether the point is valid.

    gaze_xy: (..., 2) x, y in [0, 1] (NaN = lost) -> cell (...) int64, valid (...) bool.
    Points on the far edge (x or y == 1) fall in the last cell; lost points get cell 0.
    """
    gaze_xy = np.asarray(gaze_xy, dtype=np.float64)
    rows, cols = grid
    valid = np.isfinite(gaze_xy).all(axis=-1)
    xy = np.where(valid[..., None], np.clip(gaze_xy, 0.0, 1.0), 0.0)
    col = np.minimum((xy[..., 0] * cols).astype(np.int64), cols - 1)
    row = np.minimum((xy[..., 1] * rows).astype(np.int64), rows - 1)
    return np.where(valid, row * cols + col, 0), valid


def fill_gaze(gaze: np.ndarray) -> np.ndarray:
    """Replace lost gaze samples (NaN) by the last valid one, else the next, else the centre.

    gaze: (T, 4) -> (T, 4) float32. Each eye (x, y pair) is filled on its own; a lost right
    eye with a valid left one takes the left eye's point. Used to centre fovea crops and as
    the policy's gaze input; the gaze loss still sees the original validity.
    """
    g = np.array(gaze, dtype=np.float32).reshape(-1, 4)
    for eye in (slice(0, 2), slice(2, 4)):
        pts = g[:, eye]
        ok = np.isfinite(pts).all(axis=1)
        if not ok.any():
            continue
        idx = np.where(ok, np.arange(len(pts)), -1)
        idx = np.maximum.accumulate(idx)  # last valid at or before t
        first = int(np.argmax(ok))
        idx[idx < 0] = first  # before the first valid sample: the next valid one
        g[:, eye] = pts[idx]
    right_lost = ~np.isfinite(g[:, 2:]).all(axis=1)
    g[right_lost, 2:] = g[right_lost, :2]
    g[~np.isfinite(g)] = 0.5
    return g


def episode_targets(
    states: np.ndarray,
    actions: np.ndarray,
    dual: np.ndarray,
    gaze: np.ndarray,
    horizon: int = GLOBAL_HORIZON,
    chunk: int = 1,
) -> dict[str, np.ndarray]:
    """Every target of every frame of one episode, as arrays keyed like the policy's loss.

    states (T, 20), actions (T, 20), dual (T,), gaze (T, 4) -> goal (T, 20), global
    (T, H, 20), global_mask (T, H), local (T, 20), dual_action (T,), gaze_cell (T,),
    gaze_valid (T,), and with `chunk` > 1 local_chunk (T, chunk, 20). The reference the
    training loader and the oracle agent are checked by.
    """
    states = np.asarray(states, dtype=np.float32).reshape(-1, STATE_DIM)
    actions = np.asarray(actions, dtype=np.float32).reshape(-1, STATE_DIM)
    dual = np.asarray(dual).reshape(-1).astype(np.int64)
    traj, mask = global_action(actions, dual, horizon)
    cell, valid = gaze_cell(np.asarray(gaze, dtype=np.float32).reshape(-1, 4)[:, :2])
    extra = {"local_chunk": local_chunk(states, actions, chunk)} if chunk > 1 else {}
    return extra | {
        "goal": np.broadcast_to(goal(actions), states.shape).copy(),
        "global": traj,
        "global_mask": mask,
        "local": local_action(states, actions),
        "dual_action": dual,
        "gaze_cell": cell,
        "gaze_valid": valid,
    }
