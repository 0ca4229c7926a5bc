"""The station end to end in a real headless browser (Debian's chromium, driven by
Playwright): two sessions on one dataset record an expert-assisted success and a keyboard
episode the operator ends and keeps; the dataset then validates, trains a step and
replays to its recorded outcomes.

`make test` installs chromium (`make browser`); without it this test fails and says so.
`DAA_TELEOP_SCREENSHOT=PATH` keeps the page's screenshot (docs/teleop.md shows one).
"""

import json
import os

import numpy as np
import pytest

POINTER = (0.45, 0.55)  # where the operator looks, in the left image
SMALL = ["language.encoder=hash", "language.dim=32", "language.max_tokens=8", "gaze.image_height=48",
         "gaze.image_width=64", "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32",
         "train.batch_size=4", "train.num_workers=0", "train.val_frac=0.25"]


FAKE_GAMEPAD = """
window.fakePad = {axes: [0, 0, 0, 0], buttons: new Array(17).fill(0)};
navigator.getGamepads = () => [{id: "fake", mapping: "standard", axes: window.fakePad.axes,
    buttons: window.fakePad.buttons.map((v) => ({pressed: v > 0.5, value: v}))}];
"""
"""A standard-mapping gamepad the test moves (headless chromium has none)."""


def hold_for_steps(page, n: int) -> None:
    """Wait until the simulation has taken `n` more control steps: an input held for steps,
    not milliseconds, moves the arm as far on a loaded machine as on an idle one."""
    start = page.evaluate("parseInt(document.getElementById('step').textContent)")
    page.wait_for_function(f"parseInt(document.getElementById('step').textContent) >= {start + n}",
                           timeout=60_000)


def episodes_shown(page, n: int, timeout_ms: int = 60_000) -> None:
    page.wait_for_function(f"document.getElementById('episodes').textContent.startsWith('{n} ')",
                           timeout=timeout_ms)


def stop(station) -> None:
    assert station.stop() == 0, station.stderr()[-2000:]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from playwright.sync_api import sync_playwright

    from daa.teleop.browser import StationProcess, find_chromium, launch_chromium, open_station_page

    if find_chromium() is None:
        pytest.fail("the teleop browser test needs Debian's chromium (apt-get install chromium; "
                    "`make test` installs it) or DAA_CHROMIUM=/path/to/chrome")
    root = tmp_path_factory.mktemp("browser") / "human"
    with sync_playwright() as pw:
        b = launch_chromium(pw)
        # nobody at the keys: the expert drives, the pointer gazes
        station = StationProcess(root, "--tasks", "grasp", "--assist", "expert")
        page = open_station_page(b, station.url, POINTER)
        page.keyboard.press("Enter")
        shot = os.environ.get("DAA_TELEOP_SCREENSHOT")
        if shot:  # mid-reach, for docs/teleop.md
            page.wait_for_function("parseInt(document.getElementById('step').textContent) >= 18")
            page.screenshot(path=shot)
        episodes_shown(page, 1)  # the success test ended and kept it
        stop(station)

        station = StationProcess(root, "--tasks", "grasp")  # a second session appends
        page = open_station_page(b, station.url, POINTER, FAKE_GAMEPAD)
        page.keyboard.press("Enter")
        page.wait_for_function("document.getElementById('phase').textContent === 'recording'")
        page.keyboard.down("w")
        hold_for_steps(page, 6)
        page.keyboard.up("w")
        page.keyboard.press(" ")  # close the gripper
        page.keyboard.down("f")
        hold_for_steps(page, 4)
        page.keyboard.up("f")
        page.keyboard.press("p")  # pause: the simulation stops
        page.wait_for_function("document.getElementById('phase').textContent === 'paused'")
        paused_at = page.evaluate("parseInt(document.getElementById('step').textContent)")
        page.wait_for_timeout(400)
        assert page.evaluate("parseInt(document.getElementById('step').textContent)") == paused_at
        page.keyboard.press("p")
        page.evaluate("window.fakePad.axes[3] = -1")  # right stick forward: the right arm
        hold_for_steps(page, 5)
        page.evaluate("window.fakePad.axes[3] = 0")
        page.wait_for_timeout(200)
        page.keyboard.press("Escape")
        page.wait_for_function("document.getElementById('phase').textContent === 'review'")
        page.keyboard.press("k")
        episodes_shown(page, 2)
        stats = page.evaluate("({keys: daaStats.keyToMotion, frames: daaStats.frames.length, "
                              "errors: daaStats.errors})")
        stop(station)
        b.close()
    return root, stats


def test_the_page_recorded_two_episodes_with_pointer_gaze_and_key_motion(recorded):
    from daa.data.reader import DaaDataset
    from daa.data.schema import ACTION, ARM_OFFSET, GAZE

    root, stats = recorded
    assert stats["errors"] == [] and stats["frames"] > 5 and len(stats["keys"]) >= 2
    ds = DaaDataset(root)
    metas = [ds.episode_meta(e) for e in range(ds.num_episodes)]
    assert [(m.source, m.success, m.extra["input_device"], m.extra["gaze_source"]) for m in metas] == [
        ("human", True, "scripted expert", "pointer"), ("human", False, "gamepad,keyboard", "pointer")]
    for ep in range(2):
        gaze = ds.numeric(ep)[GAZE]
        np.testing.assert_allclose(gaze[:, :2], np.broadcast_to(POINTER, gaze[:, :2].shape), atol=0.01)
    action = ds.numeric(1)[ACTION]
    left = action[:, ARM_OFFSET["left"] : ARM_OFFSET["left"] + 3]
    assert left[-1, 0] - left[0, 0] > 0.03  # W moved the left target away from the camera
    assert left[-1, 2] < left[0, 2] - 0.01  # F lowered it
    assert left[-1, 1] == pytest.approx(left[0, 1], abs=1e-6)
    right = action[:, ARM_OFFSET["right"] : ARM_OFFSET["right"] + 3]
    assert right[-1, 0] - right[0, 0] > 0.03  # the gamepad's right stick, the right arm
    np.testing.assert_allclose(right[-1, 1:], right[0, 1:], atol=1e-6)


def test_the_recording_validates_trains_and_replays_to_its_outcomes(recorded, tmp_path, capsys):
    from daa.cli import main

    root, _ = recorded
    assert main(["dataset", "validate", str(root), "--deep"]) == 0
    args = ["train", "all", "--config", "tiny", "--data", str(root), "--out", str(tmp_path / "run"),
            "--views-dir", str(tmp_path / "views"), "--train-steps", "1", "--no-progress"]
    for item in SMALL:
        args += ["--set", item]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["eval", "--agent", "oracle", "--data", str(root), "--tasks", "grasp", "--episodes", "2",
                 "--out", str(tmp_path / "oracle"), "--videos", "0", "--no-progress"]) == 0
    summary = json.loads([x for x in capsys.readouterr().out.splitlines() if x.startswith("{")][-1])
    assert summary["oracle"] == "1/2" and summary["label_mismatches"] == 0
    results = json.loads((tmp_path / "oracle" / "results.json").read_text())
    outcomes = {r["seed"]: r["success"] for r in results["episodes"]}
    from daa.data.reader import DaaDataset

    ds = DaaDataset(root)
    assert outcomes == {ds.episode_meta(e).seed: ds.episode_meta(e).success for e in range(2)}
