"""The station records what the operator did, keeps or drops it whole, and what it keeps
replays to the recorded outcome (the oracle invariant holds for human data too)."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from daa.teleop.inputs import ArmInput, OperatorInput
from daa.teleop.station import TeleopConfig, TeleopStation

SMALL = {"height": 36, "width": 64}
FORWARD = OperatorInput({"left": ArmInput(move=(0.6, -0.3, -0.8))}, device="keyboard", seq=3)
NOBODY = OperatorInput(device="none")


def record_until_done(station, operator=NOBODY, limit=300):
    """Step until the episode leaves `recording` (kept on success, or ready for review)."""
    seed = station.seed
    station.start()
    for _ in range(limit):
        station.step(operator)
        if station.phase != "recording" or station.seed != seed:
            return
    raise AssertionError("the episode did not end")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two sessions on one dataset: an expert-assisted success with a fixed pointer gaze,
    then a keyboard episode ended by the operator, a discarded one and an assisted-gaze one."""
    root = tmp_path_factory.mktemp("teleop") / "human"
    seeds = []
    station = TeleopStation(root, TeleopConfig(tasks=("grasp",), assist="expert", **SMALL))
    station.gaze.update({"x": 0.5, "y": 0.6})
    seeds.append(station.seed)
    record_until_done(station)
    station.close()
    station = TeleopStation(root, TeleopConfig(tasks=("grasp",), **SMALL))
    station.gaze.update({"x": 0.3, "y": 0.5})
    seeds.append(station.seed)
    station.start()
    for i in range(12):
        station.step(FORWARD if i != 6 else OperatorInput(toggle=("left",), device="gamepad"))
    station.end()
    assert station.phase == "review"
    station.keep()
    seeds.append(station.seed)
    station.start()
    for _ in range(3):
        station.step(FORWARD)
    station.discard()
    station.close()
    station = TeleopStation(root, TeleopConfig(tasks=("grasp",), assist="gaze", max_steps=8, **SMALL))
    seeds.append(station.seed)
    record_until_done(station, FORWARD)
    assert station.phase == "review" and "horizon" in station.message
    station.keep()
    station.close()
    return root, seeds


def test_kept_episodes_are_human_with_their_device_gaze_source_and_outcome(recorded):
    from daa.data.reader import DaaDataset

    root, seeds = recorded
    ds = DaaDataset(root)
    metas = [ds.episode_meta(e) for e in range(ds.num_episodes)]
    assert [m.source for m in metas] == ["human"] * 3
    assert [m.success for m in metas] == [True, False, False]
    assert [m.extra["input_device"] for m in metas] == ["scripted expert", "gamepad,keyboard", "keyboard"]
    assert [m.extra["gaze_source"] for m in metas] == ["pointer", "pointer", "scripted expert"]
    assert [m.extra["assist"] for m in metas] == ["expert", "none", "gaze"]
    assert [m.seed for m in metas] == [seeds[0], seeds[1], seeds[3]]  # the discarded one is gone
    assert len(set(seeds[:3])) == 3  # a session never offers a seed twice; a new one may
    # offer the seed an earlier session discarded, never one the dataset holds
    assert ds.episode_length(1) == 12 and ds.episode_length(2) == 8


def test_recorded_labels_come_from_the_fovea_rule_and_actions_are_the_sent_targets(recorded):
    from daa.data.reader import DaaDataset
    from daa.data.schema import ACTION, ARM_OFFSET, DUAL_ACTION, GAZE, STATE
    from daa.fovea import dual_action_mode

    root, _ = recorded
    ds = DaaDataset(root)
    cal = ds.calibration
    for ep in range(ds.num_episodes):
        n = ds.numeric(ep)
        labels = [dual_action_mode(s, g[:2], cal, 0.2) for s, g in zip(n[STATE], n[GAZE], strict=True)]
        np.testing.assert_array_equal(np.asarray(n[DUAL_ACTION]).reshape(-1), labels)
    keyboard = ds.numeric(1)
    o = ARM_OFFSET["left"]
    steps = np.diff(keyboard[ACTION][:, o : o + 3], axis=0)
    np.testing.assert_allclose(steps[0], np.array([0.6, -0.3, -0.8]) * 0.015, atol=1e-6)
    assert np.all(np.isfinite(keyboard[GAZE][:, 2]))  # the right gaze, from the depth


def test_the_oracle_replays_human_episodes_to_their_recorded_outcomes(recorded, tmp_path):
    from daa.data.reader import DaaDataset
    from daa.eval.experiments import replay_specs
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate

    root, _ = recorded
    ds = DaaDataset(root)
    specs = replay_specs(ds, ["grasp"], 3)
    results = evaluate([AgentSpec("oracle", "oracle", data_dir=str(root))], specs,
                       RunnerConfig(videos_per_task=0, **SMALL), tmp_path, progress=False)
    by_seed = {s.seed: s.episode for s in specs}
    assert len(results) == 3
    for r in results:
        assert r.success == ds.episode_meta(by_seed[r.seed]).success, (r.seed, r.extra)
        assert r.extra["label_mismatches"] == 0, (r.seed, r.extra["modes"])


def test_a_killed_station_loses_only_the_episode_in_progress_and_a_new_one_appends(tmp_path):
    from daa.data.reader import DaaDataset
    from daa.data.validate import validate_dataset

    root = tmp_path / "human"
    script = textwrap.dedent(f"""
        import os, signal
        from daa.teleop.inputs import OperatorInput
        from daa.teleop.station import TeleopConfig, TeleopStation
        s = TeleopStation({str(root)!r}, TeleopConfig(tasks=("grasp",), height=36, width=64))
        s.start()
        for _ in range(4):
            s.step(OperatorInput())
        s.end(); s.keep(); s.start()
        for _ in range(4):
            s.step(OperatorInput())
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr[-2000:]
    assert validate_dataset(root, deep=True) == []
    assert DaaDataset(root).num_episodes == 1
    station = TeleopStation(root, TeleopConfig(tasks=("grasp",), **SMALL))
    first = DaaDataset(root).episode_meta(0).seed
    assert station.seed != first
    station.start()
    station.step(OperatorInput())
    assert station.keep() == 1
    station.close()
    assert DaaDataset(root).num_episodes == 2
