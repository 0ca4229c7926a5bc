import json
import re
from dataclasses import replace

import pytest

from daa.config import ABLATIONS
from daa.errors import ConfigError, UnknownNameError
from daa.experiment import (
    BUDGETS,
    ExperimentConfig,
    RunPlan,
    check_plan,
    experiment,
    run_config,
    run_experiment,
)


def test_each_experiment_names_the_runs_and_agents_of_the_papers_comparison():
    ablation = experiment("ablation", ("grasp", "thread"))
    assert [a.name for a in ablation.agents] == ["daa", "no-gaze", "no-dual", "rt1", "rt1-gaze"]
    multitask = experiment("multitask", ("grasp", "thread"))
    specific = next(a for a in multitask.agents if a.name == "task-specific")
    assert dict(specific.runs) == {"grasp": "task-specific-grasp", "thread": "task-specific-thread"}
    assert {r.name: r.task_groups for r in multitask.runs}["task-specific-thread"] == ("thread",)
    multi = next(a for a in multitask.agents if a.name == "multi-task")
    assert dict(multi.runs) == {"*": "daa"}  # the ablation's run: one --out trains it once
    assert next(r for r in multitask.runs if r.name == "daa") == next(r for r in ablation.runs if r.name == "daa")
    threading = experiment("threading", ("grasp", "thread"))
    runs = {r.name: r for r in threading.runs}
    assert runs["fine-tuned"].init_from == "pretrained" and runs["pretrained"].task_groups == ("grasp",)
    assert runs["scratch"].init_from == "" and threading.tasks == ("thread",)
    lighting = experiment("lighting", ("grasp", "thread"))
    assert lighting.variations == ("lighting",)
    assert (lighting.runs, lighting.agents) == (multitask.runs, multitask.agents)  # trained once in one --out
    with pytest.raises(ConfigError, match="thread"):
        experiment("threading", ("grasp",))
    with pytest.raises(UnknownNameError):
        experiment("no-such", ("grasp",))
    peers = experiment("peers", ("grasp",))
    assert [(r.name, r.trainer) for r in peers.runs] == [("daa", "daa"), ("act", "act"),
                                                         ("diffusion", "diffusion")]
    assert next(r for r in peers.runs if r.name == "daa") == next(r for r in ablation.runs if r.name == "daa")


def test_the_peers_need_lerobot_and_say_so_before_any_work(tmp_path, monkeypatch):
    import daa.peers

    monkeypatch.setattr(daa.peers.sys, "executable", str(tmp_path / "bin" / "python"))
    with pytest.raises(ConfigError, match="lerobot-train is not installed.*lerobot_env.sh"):
        daa.peers.lerobot_bin("lerobot-train")


def test_peer_recipes_fit_our_images():
    from daa.peers import policy_args

    assert "--policy.pretrained_backbone_weights=null" in policy_args("act", 180, 320)
    assert "--policy.pretrained_backbone_weights=null" in policy_args("diffusion", 180, 320)
    with pytest.raises(ConfigError, match="unknown peer"):
        policy_args("pi0", 180, 320)


def test_a_run_config_carries_the_ablation_the_epochs_and_the_groups(tmp_path):
    budget = BUDGETS["cpu"]
    cfg = run_config(budget, RunPlan("no-gaze", ("policy.vision=global", "policy.gaze_anchor=false"),
                                     task_groups=("thread",), init_from="pretrained"), tmp_path)
    assert cfg.policy.vision == "global" and not cfg.policy.gaze_anchor
    assert cfg.train.epochs == budget.epochs and cfg.data.task_groups == ("thread",)
    assert cfg.train.init_from == str(tmp_path / "pretrained")
    assert cfg.policy.local_chunk == 10  # the shipped reference's recipe underneath
    assert cfg.policy.backbone.frozen and cfg.gaze.state_input
    assert run_config(budget, RunPlan("rt1", ABLATIONS["rt1"]), tmp_path).policy.arch == "rt1"
    assert run_config(budget, None, tmp_path).train.epochs == budget.gaze_epochs
    assert cfg.train.seed == 0 and run_config(budget, None, tmp_path, train_seed=2).train.seed == 2


def test_a_run_planned_otherwise_is_refused_not_retrained_over(tmp_path):
    run = tmp_path / "runs" / "daa"
    assert check_plan(run, {"part": "policy"}) == "new"
    run.mkdir(parents=True)
    (run / "plan.json").write_text(json.dumps({"part": "policy", "data": {"episodes": 4}}))
    assert check_plan(run, {"part": "policy", "data": {"episodes": 4}}) == "resume"
    (run / "run.json").write_text("{}")
    assert check_plan(run, {"part": "policy", "data": {"episodes": 4}}) == "done"
    with pytest.raises(ConfigError, match="data differ"):
        check_plan(run, {"part": "policy", "data": {"episodes": 6}})
    stray = tmp_path / "runs" / "other"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="no plan.json"):
        check_plan(stray, {"part": "policy"})


def test_experiment_config_rejects_nonsense(tmp_path):
    with pytest.raises(UnknownNameError):
        ExperimentConfig("ablation", "huge", tmp_path)
    with pytest.raises(UnknownNameError, match="no-such-task"):
        run_experiment(ExperimentConfig("ablation", "smoke", tmp_path / "x", tasks=("no-such-task",)))
    assert not (tmp_path / "x").exists()  # refused before anything is written
    with pytest.raises(ConfigError, match="workers"):
        ExperimentConfig("ablation", "smoke", tmp_path, workers=0)


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_ablation_smoke_trains_compares_on_paired_seeds_and_resumes(tmp_path, monkeypatch):
    """Every stage of `daa experiment ablation` on one task; the second call reuses it all."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setitem(BUDGETS, "smoke", replace(BUDGETS["smoke"], tasks=("grasp",)))
    cfg = ExperimentConfig("ablation", "smoke", tmp_path / "x", workers=2,
                           variations=("background=random",))
    doc = run_experiment(cfg, progress=False)
    out = tmp_path / "x"
    from daa.data.reader import DaaDataset

    data = DaaDataset(out / "data")  # the training data's variations are the ones asked for
    assert {data.episode_meta(e).background for e in range(data.num_episodes)} == {"random"}
    assert set(doc["success"]) == {"daa", "no-gaze", "no-dual", "rt1", "rt1-gaze", "expert"}
    assert all(s["trials"] == 1 for s in doc["success"].values())
    nogaze = json.loads((out / "runs" / "no-gaze" / "config.json").read_text())["policy"]
    assert nogaze["vision"] == "global" and not nogaze["gaze_anchor"]
    rt1 = json.loads((out / "runs" / "rt1-gaze" / "config.json").read_text())["policy"]
    assert rt1["arch"] == "rt1" and rt1["vision"] == "foveated" and not rt1["dual_action"]
    results = json.loads((out / "ablation" / "results.json").read_text())
    seeds = {a: {e["seed"] for e in results["episodes"] if e["agent"] == a} for a in doc["success"]}
    assert len({frozenset(s) for s in seeds.values()}) == 1  # the same seeds for everyone
    assert results["meta"]["training seed"] == 0
    table = (out / "ablation" / "table.md").read_text()
    assert "| no-dual |" in table and "against daa" in table
    report = (out / "ablation" / "report.md").read_text()
    assert (out / "ablation" / "figures" / "task_group.png").is_file()
    links = re.findall(r"\]\(([^)]+\.mp4)\)", report)
    assert links and all((out / "ablation" / link).is_file() for link in links)  # from the report's folder
    stamp = (out / "runs" / "daa" / "run.json").stat().st_mtime_ns
    evaluated = json.loads((out / "ablation" / "stages.json").read_text())["eval"]
    again = run_experiment(cfg, progress=False)
    assert json.loads((out / "ablation" / "stages.json").read_text())["eval"] == evaluated  # found, not timed again
    assert again["success"] == doc["success"]
    assert (out / "runs" / "daa" / "run.json").stat().st_mtime_ns == stamp  # reused, not retrained
