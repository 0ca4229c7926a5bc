"""Off a terminal, progress is sparse plain lines, not carriage-return redraws."""

import io

from daa.logs import LineStream


def test_carriage_returns_become_one_line_per_update():
    out = io.StringIO()
    stream = LineStream(out)
    stream.write("\rtrain:  10%")
    stream.write("\rtrain:  20%")
    stream.write("\n")
    assert out.getvalue() == "\ntrain:  10%\ntrain:  20%\n"
    assert stream.getvalue() == out.getvalue()  # everything else is the stream's own


def test_a_generate_log_has_no_carriage_return(tmp_path):
    import os
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "daa.cli", "generate", "--tasks", "grasp", "--episodes", "1",
                           "--height", "36", "--width", "64", "--out", str(tmp_path / "d")],
                          capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"}, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "\r" not in proc.stderr and "episodes: 100%" in proc.stderr
