import pytest

from daa.cli import main
from daa.eval.metrics import EpisodeResult
from daa.eval.results import save_results


def test_report_command_renders_an_evaluation_folder(tmp_path, capsys):
    eps = [EpisodeResult("daa", "grasp", "grasp", s, s % 2 == 0, 10) for s in range(4)]
    save_results(tmp_path, eps, {})
    assert main(["report", str(tmp_path)]) == 0
    assert "2 of 4" in (tmp_path / "report.md").read_text()


def test_report_command_on_an_empty_folder_is_one_error_line(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.json" in err[0]


def test_eval_without_an_agent_says_what_is_missing(tmp_path, capsys):
    assert main(["eval", "--out", str(tmp_path / "e"), "--tasks", "grasp"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--agent" in err[0]


def test_eval_names_an_unknown_task(tmp_path, capsys):
    assert main(["eval", "--agent", "expert", "--out", str(tmp_path / "e"), "--tasks", "juggle"]) == 1
    assert "juggle" in capsys.readouterr().err


def test_eval_rejects_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["eval", "--agent", f"daa={tmp_path}", "--out", str(tmp_path / "e"), "--tasks", "grasp"]) == 1
    assert "not a training run" in capsys.readouterr().err


def test_eval_oracle_needs_the_dataset_it_replays(tmp_path, capsys):
    assert main(["eval", "--agent", "oracle", "--out", str(tmp_path / "e"), "--tasks", "grasp"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs the dataset it replays (daa eval --data DATA)" in err[0]
    assert main(["eval", "--agent", "expert", "--horizon", "0", "--out", str(tmp_path / "e")]) == 1
    assert "--horizon" in capsys.readouterr().err


@pytest.mark.parametrize("flag, value", [("--workers", "0"), ("--workers", "-1"),
                                         ("--device", "bogus"), ("--device", "cuda:x"),
                                         ("--controller", "max_horizon=-1"),
                                         ("--controller", "fixation=0"),
                                         ("--controller", "fixation_frac=wide"),
                                         ("--controller", "annotator=no/such/ckpt")])
def test_eval_names_a_bad_flag_before_any_work(flag, value, tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["eval", "--agent", "expert", "--tasks", "grasp", "--out", str(out), flag, value]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0] and value.split("=")[0] in err[0], err
    assert not out.exists()


def test_controller_settings_reach_the_controller():
    from daa.eval.cli import controller_settings

    config, annotator = controller_settings(["fixation_frac=0", "max_horizon=0", "stereo_matching=false"])
    assert (config.fixation_frac, config.max_horizon, config.stereo_matching, annotator) == (0.0, 0, False, "")


def test_eval_names_a_bad_agent_flag_before_any_work(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["eval", "--agent", "small", "--out", str(out)]) == 1
    assert "--agent 'small': expected NAME=RUN" in capsys.readouterr().err
    assert main(["eval", "--agent", f"small={tmp_path}", "--out", str(out)]) == 1
    assert "not a training run folder" in capsys.readouterr().err
    assert main(["eval", "--agent", "expert", "--agent", "expert", "--out", str(out)]) == 1
    assert "two agents are named 'expert'" in capsys.readouterr().err
    assert not out.exists()


def test_eval_oracle_runs_beside_the_expert_only(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    assert main(["eval", "--agent", "oracle", "--agent", f"daa={tmp_path / 'run'}", "--data", str(tmp_path),
                 "--out", str(tmp_path / "e")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "only the expert" in err[0]


def test_eval_gaze_run_must_be_a_run(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    for kind in ("", "expert-gaze:"):
        assert main(["eval", "--agent", f"{kind}a={tmp_path / 'run'}@{tmp_path / 'none'}",
                     "--out", str(tmp_path / "e2")]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not a training run folder" in err[0] and "none" in err[0]


def test_eval_refuses_data_of_another_size_than_the_run_learned_from(tmp_path, capsys):
    import json
    import shutil
    from pathlib import Path

    from daa.data.schema import Schema
    from daa.data.synthetic import write_sample_dataset

    run = tmp_path / "run"
    shutil.copytree(Path(__file__).resolve().parents[2] / "models" / "reference", run,
                    ignore=shutil.ignore_patterns("checkpoint", "members"))
    (run / "run.json").write_text(json.dumps({"steps": 1, "data": {"size": [180, 320]}}))
    write_sample_dataset(tmp_path / "d", episodes=1, length=3, schema=Schema(image_height=72, image_width=128))
    out = tmp_path / "e"
    assert main(["eval", "--agent", f"daa={run}", "--data", str(tmp_path / "d"), "--tasks", "grasp",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "128x72" in err[0] and "320x180" in err[0], err
