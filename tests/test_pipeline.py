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


def test_a_job_ended_by_sigterm_keeps_the_seconds_its_stage_worked(tmp_path):
    """A session that ends sends SIGTERM: the stopped stage's seconds must not be lost, or
    the resumed run's provenance reports only the resume's."""
    import signal
    import subprocess
    import sys

    script = (
        "import sys, time\n"
        "from daa.cli import stops_on_sigterm, Terminated\n"
        "from daa.pipeline import Pipeline\n"
        "try:\n"
        "    with stops_on_sigterm(), Pipeline(sys.argv[1], 1).stage('generate', 'generating'):\n"
        "        time.sleep(60)\n"
        "except Terminated:\n"
        "    sys.exit(143)\n"
    )
    job = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert "generating" in job.stdout.readline() + job.stdout.readline()  # the stage began
    job.send_signal(signal.SIGTERM)
    assert job.wait(timeout=30) == 143
    record = json.loads((tmp_path / STAGES_FILE).read_text())
    assert record["generate"]["runs"] == 1 and record["generate"]["wall_s"] >= 0.0
