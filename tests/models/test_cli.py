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
    assert "unknown recipe or preset 'huge'" in err and "Traceback" not in err
    bad = tmp_path / "cfg.json"
    bad.write_text('{"policy": {"widht": 3}}')
    assert main(["model", "summary", "--config", str(bad)]) == 1
    assert "policy.widht" in capsys.readouterr().err


def test_model_summary_counts_an_ablation_or_baseline(capsys):
    args = ["model", "summary", "--config", "models/reference/config.json"]
    assert main(args) == 0
    daa = capsys.readouterr().out
    assert main([*args, "--ablation", "rt1"]) == 0
    rt1 = capsys.readouterr().out
    assert "policy.decoder" in daa and "policy.decoder" not in rt1  # RT-1 has no decoder
    assert "policy.backbone (frozen)" in daa and "(frozen)" not in rt1.replace("encoder (frozen)", "")
    assert "1,424,384" in rt1  # its FiLM conditioner

