from daa.cli import main


def test_generate_with_an_unknown_task_prints_one_error_line(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "ds"), "--tasks", "fly", "--episodes", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("daa: error: unknown task 'fly'; valid: ")
    assert all(t in err[0] for t in ("grasp", "place", "bottle", "move-bowl", "thread"))


def test_generate_with_a_bad_variation_names_it(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "ds"), "--variations", "lighting=dark"]) == 1
    assert "unknown lighting 'dark'" in capsys.readouterr().err
