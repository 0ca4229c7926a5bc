"""The two-way LeRobot 0.6 check, run when the side env `.venv-lerobot` exists."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PYTHON = REPO / ".venv-lerobot" / "bin" / "python"


@pytest.mark.slow
@pytest.mark.skipif(
    not PYTHON.exists(), reason="no .venv-lerobot (build it with scripts/lerobot_env.sh)"
)
def test_lerobot_reads_our_datasets_and_we_read_theirs(tmp_path, monkeypatch):
    """Also on a `daa generate` dataset in its default form (mp4 cameras + depth):
    LeRobotDataset reads it, `lerobot-train` trains ACT on it, `lerobot-doctor` passes it."""
    from daa.sim.generate import generate

    monkeypatch.setenv("MUJOCO_GL", "egl")
    generate(tmp_path / "gen", ["grasp"], 2, workers=1, height=72, width=128, progress=False)
    proc = subprocess.run(
        [str(PYTHON), str(REPO / "scripts" / "lerobot_check.py"), "--workdir", str(tmp_path / "w"),
         "--generated", str(tmp_path / "gen")],
        capture_output=True,
        text=True,
        timeout=1200,
        cwd=REPO,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "two-way LeRobot check: PASSED" in proc.stdout
