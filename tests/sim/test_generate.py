import pytest

from daa.data.facts import (
    LEGACY_CONTROLLER_KP,
    recorded_antialias,
    recorded_controller_kp,
    training_facts,
)
from daa.data.schema import EpisodeMeta
from daa.data.writer import DatasetWriter
from daa.errors import ConfigError, UnknownNameError
from daa.sim.config import SimConfig
from daa.sim.generate import candidate_seed, episode_variation, generate, parse_variations


def test_variation_lists_parse_and_reject_unknown_names():
    v = parse_variations(["lighting=easy,difficult", "background=gray"])
    assert v["lighting"] == ("easy", "difficult") and v["background"] == ("gray",)
    assert v["object_set"] == ("train",)
    assert "gray" not in parse_variations(None)["background"]  # held out by default
    with pytest.raises(UnknownNameError, match="lighting 'dark'"):
        parse_variations(["lighting=dark"])
    with pytest.raises(UnknownNameError, match="variation 'weather'"):
        parse_variations(["weather=rain"])
    with pytest.raises(ConfigError, match="key=value"):
        parse_variations(["easy"])


def test_seeds_and_variations_are_stable():
    assert candidate_seed(0, "grasp", 3) == candidate_seed(0, "grasp", 3) != candidate_seed(0, "grasp", 4)
    assert candidate_seed(0, "grasp", 0) != candidate_seed(1, "grasp", 0)
    v = parse_variations(None)
    assert episode_variation(v, 123) == episode_variation(v, 123)


def test_a_resume_writes_depth_in_the_datasets_own_form(tmp_path):
    """New datasets store `depth.left` arrays; one holding an older form keeps it."""
    from daa.data.schema import Schema
    from daa.data.synthetic import write_sample_dataset
    from daa.sim.generate import dataset_schema

    assert dataset_schema(tmp_path / "new", None, None, None, None).depth_storage == "array"
    old = Schema(image_height=16, image_width=24, depth=True, depth_storage="image")
    write_sample_dataset(tmp_path / "old", episodes=1, length=3, schema=old)
    resumed = dataset_schema(tmp_path / "old", None, None, None, None)
    assert resumed == old


def test_unknown_task_is_rejected_before_anything_runs(tmp_path):
    with pytest.raises(UnknownNameError, match="unknown task 'fly'"):
        generate(tmp_path / "ds", ["fly"], 1)
    assert not (tmp_path / "ds").exists()


def test_generate_writes_then_resumes_without_redoing_episodes(tmp_path):
    out = tmp_path / "ds"
    first = generate(out, ["grasp"], 1, height=36, width=64, depth=True, progress=False)
    s = first.tasks["grasp"]
    assert s.kept == 1 and s.attempted == s.kept + s.failed + s.errors and not first.errors
    again = generate(out, ["grasp"], 1, height=36, width=64, depth=True, progress=False)
    assert again.tasks["grasp"].existing == 1 and again.tasks["grasp"].attempted == 0
    with DatasetWriter(out, __import__("daa.data.schema").data.schema.Schema(36, 64, True)) as w:
        metas = w.episode_metas()
    assert len(metas) == 1 and metas[0].seed is not None and metas[0].task_group == "grasp"
    assert "grasp" in first.table()
    assert "- episodes: 1," in (out / "README.md").read_text()  # the dataset card


def test_the_arm_stiffness_is_recorded_and_a_dataset_keeps_one(tmp_path):
    """Commands are learnt for one arm's dynamics: evaluation must simulate the same arm."""
    out = tmp_path / "ds"
    generate(out, ["grasp"], 1, height=36, width=64, depth=False, progress=False, controller_kp=2500.0)
    facts = training_facts(out)
    assert facts.controller_kp == 2500.0 and facts.size == (36, 64)
    with pytest.raises(ConfigError, match="arm stiffness 2500.0"):
        generate(out, ["grasp"], 2, height=36, width=64, depth=False, progress=False, controller_kp=700.0)
    again = generate(out, ["grasp"], 1, progress=False)  # the dataset's size, depth and arm
    assert again.tasks["grasp"].existing == 1 and again.tasks["grasp"].attempted == 0


def test_antialiasing_is_recorded_and_a_dataset_is_rendered_one_way(tmp_path):
    """A policy sees images like its data's: evaluation must render them the same way."""
    out = tmp_path / "ds"
    generate(out, ["grasp"], 1, height=36, width=64, depth=False, progress=False, antialias=False)
    assert training_facts(out).antialias is False
    with pytest.raises(ConfigError, match="rendered without antialiasing"):
        generate(out, ["grasp"], 2, progress=False, antialias=True)
    again = generate(out, ["grasp"], 2, progress=False)  # resumes without it
    assert again.tasks["grasp"].kept == 1 and training_facts(out).antialias is False


def test_command_noise_is_recorded_per_episode_and_in_the_card(tmp_path):
    """A user mixing clean and noisy demonstrations must be able to tell them apart."""
    out = tmp_path / "ds"
    generate(out, ["grasp"], 1, height=36, width=64, depth=False, progress=False, noise=0.01,
             local_noise=0.003)
    with DatasetWriter(out, __import__("daa.data.schema").data.schema.Schema(36, 64, False)) as w:
        (meta,) = w.episode_metas()
    assert meta.extra["command_noise_m"] == 0.01 and meta.extra["command_noise_local_m"] == 0.003
    card = (out / "README.md").read_text()
    assert "while reaching (m, episodes): 0.01: 1" in card and "in local frames (m, episodes): 0.003: 1" in card
    with pytest.raises(ConfigError, match="local noise must be >= 0"):
        generate(out, ["grasp"], 1, progress=False, local_noise=-0.001)


def test_episodes_from_before_the_stiffness_was_recorded_read_as_the_old_arm():
    assert recorded_controller_kp(EpisodeMeta(task_group="grasp", source="sim")) == LEGACY_CONTROLLER_KP
    assert recorded_controller_kp(EpisodeMeta(task_group="grasp", source="real")) is None
    assert recorded_controller_kp(EpisodeMeta(task_group="grasp", extra={"controller_kp": 2500})) == 2500.0
    assert recorded_antialias(EpisodeMeta(task_group="grasp", source="sim")) is True  # MuJoCo's default then
    assert recorded_antialias(EpisodeMeta(task_group="grasp", extra={"antialias": False})) is False
    with pytest.raises(ConfigError, match="controller_kp must be positive"):
        SimConfig(controller_kp=0)


def test_a_renderer_that_cannot_start_stops_generation_instead_of_failing_every_seed(tmp_path, monkeypatch):
    import mujoco

    from daa.errors import RenderError

    def no_gl(*args, **kwargs):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "MjrContext", no_gl)
    monkeypatch.setattr("daa.sim.generate._ENVS", {})  # no environment cached by another test
    with pytest.raises(RenderError, match="cannot render"):
        generate(tmp_path / "d", ["grasp"], 2, workers=1, height=36, width=64, progress=False)


@pytest.mark.slow
def test_two_workers_write_the_episodes_of_one_worker_in_the_same_order(tmp_path):
    """Whichever worker finishes first, the dataset is the same: its episode order decides
    the training split and batches, so `make demo` reproduces its numbers."""
    from daa.data.reader import DaaDataset

    def order(workers):
        out = tmp_path / f"w{workers}"
        generate(out, ["grasp", "bottle"], 2, workers=workers, height=36, width=64, progress=False)
        ds = DaaDataset(out)
        return [(ds.episode_meta(i).task_group, ds.episode_meta(i).seed, ds.episode_length(i))
                for i in range(len(ds.episodes))]

    one = order(1)
    assert len(one) == 4 and order(2) == one



@pytest.mark.slow
def test_generate_killed_at_any_moment_resumes_to_the_episodes_asked_for(tmp_path):
    """SIGKILL of `daa generate` before its first episode and after some: what is on disk
    stays a valid dataset of whole episodes, and a rerun completes it, no seed twice."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    from daa.data.reader import DaaDataset
    from daa.data.validate import validate_dataset

    out = tmp_path / "d"
    cmd = [sys.executable, "-m", "daa.cli", "generate", "--out", str(out), "--tasks", "grasp",
           "--episodes", "3", "--height", "36", "--width", "64", "--workers", "1", "--no-progress"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}

    def episodes() -> int:
        try:
            return json.loads((out / "meta" / "info.json").read_text())["total_episodes"]
        except (OSError, ValueError, KeyError):
            return 0

    for until in (lambda: True, lambda: episodes() >= 1):  # at once; after one episode
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        while not until() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if (out / "meta" / "info.json").is_file():
            assert validate_dataset(out) == []
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    assert validate_dataset(out, deep=True) == []
    ds = DaaDataset(out)
    seeds = [ds.episode_meta(e).seed for e in range(ds.num_episodes)]
    assert len(seeds) == 3 and len(set(seeds)) == 3
