from daa.cli import main


def test_model_summary_prints_every_part(capsys):
    assert main(["model", "summary", "--config", "tiny", "--set", "language.encoder=hash",
                 "--set", "language.dim=32"]) == 0
    out = capsys.readouterr().out
    for part in ("gaze.backbone", "policy.film", "policy.encoder", "policy.decoder", "total"):
        assert part in out


def test_model_summary_reports_a_bad_config_in_one_line(capsys, tmp_path):
    assert main(["model", "summary", "--config", "huge"]) == 1
    err = capsys.readouterr().err
    assert "unknown preset 'huge'" in err and "Traceback" not in err
    bad = tmp_path / "cfg.json"
    bad.write_text('{"policy": {"widht": 3}}')
    assert main(["model", "summary", "--config", str(bad)]) == 1
    assert "policy.widht" in capsys.readouterr().err
