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


def test_a_long_commands_closing_line_says_what_it_wrote_its_figures_and_its_time():
    from daa.logs import Done

    done = Done("data/sim", Done.successes({"daa": {"successes": 3, "trials": 6}, "expert": {"successes": 6, "trials": 6}}))
    assert done.line("eval", 42.0) == "daa eval: done in 42.0 s; wrote data/sim; daa 3/6, expert 6/6"
    assert done.line("demo", 1500.0).startswith("daa demo: done in 25.0 min;")
