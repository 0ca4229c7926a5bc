from daa.cli import main


def test_generate_with_an_unknown_task_prints_one_error_line(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "ds"), "--tasks", "fly", "--episodes", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["daa: error: unknown task 'fly'; valid: bottle, grasp, move-bowl, place"]


def test_generate_with_a_bad_variation_names_it(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "ds"), "--variations", "lighting=dark"]) == 1
    assert "unknown lighting 'dark'" in capsys.readouterr().err
