"""A resumed command reports the seconds its stages really worked, not a resume's."""

import json

from daa.pipeline import STAGES_FILE, Pipeline


def _run(out, work: dict[str, bool], clock, seconds: dict[str, float]):
    pipe = Pipeline(out, len(work))
    for name, did in work.items():
        with pipe.stage(name, name, resumes=name != "eval") as stage:
            clock["t"] += seconds[name]
            if not did:
                stage.reused()
    return pipe


def test_a_resumed_stage_adds_its_work_and_a_finished_one_keeps_its_seconds(tmp_path, monkeypatch):
    clock = {"t": 0.0}
    monkeypatch.setattr("daa.pipeline.time.perf_counter", lambda: clock["t"])
    _run(tmp_path, {"generate": True, "train": True}, clock, {"generate": 100, "train": 50})  # stopped in train
    pipe = _run(tmp_path, {"generate": False, "train": True, "eval": True}, clock,
                {"generate": 2, "train": 70, "eval": 30})
    assert pipe.wall_s() == {"generate": 100, "train": 120, "eval": 30}
    pipe = _run(tmp_path, {"generate": False, "train": False, "eval": True}, clock,
                {"generate": 2, "train": 3, "eval": 40})
    assert pipe.wall_s() == {"generate": 100, "train": 120, "eval": 40}  # an evaluation is redone whole
    assert json.loads((tmp_path / STAGES_FILE).read_text())["train"] == {"wall_s": 120, "runs": 2}


def test_a_stage_stopped_part_way_keeps_the_seconds_it_worked(tmp_path, monkeypatch):
    clock = {"t": 0.0}
    monkeypatch.setattr("daa.pipeline.time.perf_counter", lambda: clock["t"])
    pipe = Pipeline(tmp_path, 1)
    try:
        with pipe.stage("train", "train"):
            clock["t"] += 60
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert Pipeline(tmp_path, 1).wall_s() == {"train": 60}
