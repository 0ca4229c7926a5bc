"""`daa dataset info|validate|show|sample` end to end on a small dataset."""

from __future__ import annotations

import av
import numpy as np
from PIL import Image

from daa.cli import main


def test_sample_info_validate_show(tmp_path, capsys):
    root = tmp_path / "ds"
    assert main(["dataset", "sample", str(root), "--episodes", "4", "--length", "8"]) == 0
    assert main(["dataset", "info", str(root)]) == 0
    out = capsys.readouterr().out
    assert "episodes  4" in out and "task group" in out and "grasp" in out and "move-bowl" in out
    assert main(["dataset", "validate", str(root)]) == 0
    assert "valid" in capsys.readouterr().out
    png, mp4 = tmp_path / "sheet.png", tmp_path / "ep.mp4"
    assert main(["dataset", "show", str(root), "--episode", "1", "--out", str(png)]) == 0
    sheet = np.asarray(Image.open(png))
    assert sheet.shape[1] == 4 * 2 * 160 and sheet.std() > 0
    assert main(["dataset", "show", str(root), "--episode", "1", "--out", str(mp4)]) == 0
    with av.open(str(mp4)) as c:
        assert c.streams.video[0].width == 320 and sum(1 for _ in c.decode(video=0)) >= 6


def test_show_refuses_an_unknown_output_type(tmp_path, capsys):
    root = tmp_path / "ds"
    main(["dataset", "sample", str(root), "--episodes", "1", "--length", "4"])
    assert main(["dataset", "show", str(root), "--out", str(tmp_path / "x.gif")]) == 1
    assert ".png" in capsys.readouterr().err
