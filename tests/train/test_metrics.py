"""`metrics.jsonl` with a half-written last line (what a kill during a write leaves) still
reads, plots and resumes; damage anywhere else is a one-line error naming the file and line.
Files are written by hand: nothing is trained."""

import json

import pytest

from daa.errors import CheckpointError
from daa.train.metrics import METRICS, RunLog, plot_curves, read_metrics


def record(step, kind="train"):
    r = {"kind": kind, "step": step, "epoch": 0, "loss": {"total": 1.0 / step, "gaze": 2.0 / step}}
    return r | ({"lr": 1e-3, "samples_per_s": 10.0} if kind == "train" else {})


def lines(*records):
    return "".join(json.dumps(r) + "\n" for r in records)


@pytest.fixture
def killed(tmp_path):
    """A run folder whose metrics.jsonl was cut in the middle of its fourth line."""
    full = lines(record(1), record(2), record(3, "val"), record(4))
    (tmp_path / METRICS).write_text(full[: len(full) - 30])
    return tmp_path


def test_read_metrics_skips_a_half_written_last_line(killed):
    assert [r["step"] for r in read_metrics(killed)] == [1, 2, 3]


def test_a_last_line_cut_inside_a_multibyte_character_is_skipped(tmp_path):
    text = lines(record(1)).encode() + json.dumps({"kind": "train", "note": "\u00e9"},
                                                  ensure_ascii=False).encode()[:-3]
    (tmp_path / METRICS).write_bytes(text)
    assert [r["step"] for r in read_metrics(tmp_path)] == [1]


def test_curves_are_drawn_despite_a_half_written_last_line(killed):
    out = plot_curves(killed)
    assert out is not None and out.is_file() and out.stat().st_size > 0


def test_resume_truncation_drops_the_half_written_line_and_appends_cleanly(killed):
    log = RunLog(killed, tensorboard=False)
    log.truncate_after(2)
    assert (killed / METRICS).read_text() == lines(record(1), record(2))
    log.write(record(3))
    log.close()
    assert [r["step"] for r in read_metrics(killed)] == [1, 2, 3]


def test_truncation_to_step_zero_empties_a_stale_log(killed):
    RunLog(killed, tensorboard=False).truncate_after(0)
    assert read_metrics(killed) == []


@pytest.mark.parametrize("bad", ["{\"kind\": \"tr", "[1, 2]", "{\"kind\": \"train\"}",
                                 "{\"kind\": \"train\", \"step\": \"2\"}"])
def test_a_damaged_line_that_is_not_the_last_names_file_and_line(tmp_path, bad):
    (tmp_path / METRICS).write_text(lines(record(1)) + bad + "\n" + lines(record(3)))
    with pytest.raises(CheckpointError, match=r"metrics\.jsonl: line 2"):
        read_metrics(tmp_path)
    with pytest.raises(CheckpointError, match=r"metrics\.jsonl: line 2"):
        RunLog(tmp_path, tensorboard=False).truncate_after(5)


def test_curves_are_smoothed_by_a_running_mean():
    from daa.train.metrics import smooth

    assert smooth([1, 3, 5, 7], 2) == [1.0, 2.0, 4.0, 6.0]
    assert smooth([4, 2], 1) == [4.0, 2.0]
