"""An evaluation renders at what its runs learned from, and holds out every training seed."""

import json

import pytest

from daa.data.schema import Schema
from daa.data.synthetic import write_sample_dataset
from daa.errors import ConfigError
from daa.eval.agents import AgentSpec
from daa.eval.setup import plan_evaluation


def _run(path, size, seeds=(), lengths=None, kp=2500.0):
    path.mkdir(parents=True)
    (path / "config.json").write_text("{}")
    facts = {"size": list(size), "seeds": list(seeds), "lengths": lengths or {"grasp": [40]},
             "controller_kp": kp}
    (path / "run.json").write_text(json.dumps({"steps": 1, "data": facts}))
    return AgentSpec("daa", "daa", str(path))


def test_the_run_says_the_size_stiffness_and_horizons_without_its_data(tmp_path):
    agent = _run(tmp_path / "run", (90, 160), lengths={"grasp": [30, 40]}, kp=1800.0)
    plan = plan_evaluation([agent, AgentSpec("expert", "expert")], ["grasp"], 2)
    assert (plan.runner.height, plan.runner.width, plan.runner.controller_kp) == (90, 160, 1800.0)
    assert {s.max_steps for s in plan.specs} == {60}  # 1.5 x the longest demonstration
    assert plan_evaluation([agent], ["grasp"], 2, horizon=7).specs[0].max_steps == 7
    assert plan_evaluation([agent], ["grasp"], 1, ray_address="").runner.ray_address == ""  # daa eval --ray


def test_a_training_seed_is_never_an_evaluation_seed(tmp_path):
    agent = _run(tmp_path / "run", (90, 160), seeds=[2**31 + 1])
    with pytest.raises(ConfigError, match="were used for training"):
        plan_evaluation([agent], ["grasp"], 2)
    assert {s.seed for s in plan_evaluation([agent], ["grasp"], 1).specs} == {2**31}


def test_runs_of_two_sizes_are_evaluated_apart(tmp_path):
    a, b = _run(tmp_path / "a", (90, 160)), _run(tmp_path / "b", (180, 320))
    with pytest.raises(ConfigError, match="different image sizes"):
        plan_evaluation([a, AgentSpec("b", "daa", b.run_dir)], ["grasp"], 1)


def test_data_of_another_size_than_the_runs_is_refused_and_the_oracle_replays_its_own(tmp_path):
    write_sample_dataset(tmp_path / "d", episodes=2, length=5, schema=Schema(image_height=72, image_width=128))
    with pytest.raises(ConfigError, match="128x72"):
        plan_evaluation([_run(tmp_path / "run", (90, 160))], ["grasp"], 1, data=tmp_path / "d")
    plan = plan_evaluation([AgentSpec("oracle", "oracle", data_dir=str(tmp_path / "d"))], ["grasp"], 1,
                           data=tmp_path / "d")
    assert (plan.runner.height, plan.runner.width) == (72, 128)
    assert plan.specs and all(s.episode >= 0 for s in plan.specs)


def test_a_shipped_folder_gives_its_longest_episodes_and_silence_about_lengths_is_warned(tmp_path, capsys):
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "provenance.json").write_text(json.dumps(
        {"image_size": [90, 160], "data": {"controller_kp": 2500.0, "longest_episode": {"grasp": 41}}}))
    agent = AgentSpec("ref", "daa", str(shipped))
    assert {s.max_steps for s in plan_evaluation([agent], ["grasp"], 1).specs} == {62}
    assert "warning" not in capsys.readouterr().err
    plan = plan_evaluation([agent], ["grasp", "thread"], 1)  # thread's length is not recorded
    assert {s.task: s.max_steps for s in plan.specs}["thread"] == 0  # the runner's default
    assert "thread episodes last" in capsys.readouterr().err
    plan_evaluation([agent], ["grasp", "thread"], 1, horizon=90)
    assert "warning" not in capsys.readouterr().err
