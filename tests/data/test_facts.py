"""A run keeps the facts of its data, so evaluation renders at the size the policy saw."""

import json

from daa.data.facts import TrainingFacts, run_facts, training_facts
from daa.data.schema import Schema
from daa.data.synthetic import write_sample_dataset


def test_the_facts_of_a_dataset_survive_json(tmp_path):
    write_sample_dataset(tmp_path / "d", episodes=3, length=5, schema=Schema(image_height=24, image_width=32))
    facts = training_facts(tmp_path / "d")
    assert facts.size == (24, 32) and sum(map(len, facts.lengths.values())) == 3
    assert TrainingFacts.from_dict(json.loads(json.dumps(facts.to_dict()))) == facts


def test_a_run_gives_its_own_facts_then_a_shipped_models_then_none(tmp_path):
    assert run_facts(tmp_path) is None
    (tmp_path / "provenance.json").write_text(json.dumps(
        {"image_size": [180, 320], "data": {"controller_kp": 2500.0}}))
    assert run_facts(tmp_path) == TrainingFacts((180, 320), frozenset(), {}, 2500.0)
    recorded = TrainingFacts((72, 128), frozenset({3, 5}), {"grasp": [40, 44]}, 700.0)
    (tmp_path / "run.json").write_text(json.dumps({"steps": 2, "data": recorded.to_dict()}))
    assert run_facts(tmp_path) == recorded


def test_each_agent_renders_as_its_run_learned(tmp_path):
    """The shipped reference learned from antialiased images, a demo's run may not have:
    one evaluation renders each agent's episodes like its own data."""
    from daa.eval.agents import AgentSpec, renders_antialiased

    old, new = tmp_path / "old", tmp_path / "new"
    for run, facts in ((old, TrainingFacts((36, 64), frozenset(), {})),  # before the record
                       (new, TrainingFacts((36, 64), frozenset(), {}, 2500.0, antialias=False))):
        run.mkdir()
        (run / "run.json").write_text(json.dumps({"steps": 1, "data": facts.to_dict()}))
    assert renders_antialiased(AgentSpec("a", run_dir=str(old)), False) is True
    assert renders_antialiased(AgentSpec("b", run_dir=str(new)), True) is False
    assert renders_antialiased(AgentSpec("expert", "expert"), False) is False  # the evaluation's
    assert renders_antialiased(AgentSpec("c", run_dir=str(tmp_path / "none")), True) is True
