import json

import pytest

from daa.demo import DemoConfig, run_demo
from daa.errors import ConfigError


@pytest.mark.slow
@pytest.mark.timeout(600)  # 190 s alone, 220 s beside another test file
def test_demo_end_to_end_smoke_writes_an_honest_report(tmp_path, monkeypatch):
    """A few episodes, a few training steps, one evaluation episode: every stage runs."""
    import torch

    monkeypatch.setenv("MUJOCO_GL", "egl")
    torch.set_num_threads(1)  # two spinning threads on a shared 2-core box crawl
    cfg = DemoConfig(
        out=tmp_path / "demo", train_episodes=2, eval_episodes=1, height=72, width=128,
        train_steps=2, max_steps=6, workers=1, videos=1,
        overrides=["train.batch_size=4"],
    )
    doc = run_demo(cfg, progress=False)
    out = tmp_path / "demo"
    assert run_demo(cfg, progress=False)["training"] == doc["training"]  # finished runs reused
    assert doc["training"]["steps"] == 2 and doc["gaze_training"]["steps"] == 2  # trained apart
    assert (out / "run" / "checkpoint" / "policy.safetensors").is_file()
    assert (out / "run-gaze" / "checkpoint" / "gaze.safetensors").is_file()
    policy_cfg = json.loads((out / "run" / "config.json").read_text())
    gaze_cfg = json.loads((out / "run-gaze" / "config.json").read_text())
    assert policy_cfg["train"]["vision_cache"] and not gaze_cfg["train"]["vision_cache"]
    assert policy_cfg["train"]["batch_size"] == gaze_cfg["train"]["batch_size"] == 4  # --set wins
    assert set(doc["success"]) == {"daa", "expert"}
    from daa.sim import BASE_TASKS

    for agent in ("daa", "expert"):
        assert doc["success"][agent]["trials"] == cfg.eval_episodes * len(BASE_TASKS)
    results = json.loads((out / "eval" / "results.json").read_text())
    agents = {e["agent"] for e in results["episodes"]}
    assert agents == {"daa", "expert"}
    assert all(e["steps"] >= 1 and not e["extra"].get("error") for e in results["episodes"])
    report = (out / "eval" / "report.md").read_text()
    assert "The policy `daa` succeeded in" in report and "scripted expert" in report
    assert any((out / "eval" / "videos").rglob("*.mp4"))
    assert json.loads((out / "demo.json").read_text())["timings_s"]["total_s"] > 0


def test_demo_config_rejects_nonsense():
    with pytest.raises(ConfigError, match="eval_episodes"):
        DemoConfig(eval_episodes=0)
