"""The README's result rows come from the evaluations' own files."""

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "readme_results.py"


def _script():
    spec = importlib.util.spec_from_file_location("readme_results", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rate(s, n):
    return {"successes": s, "trials": n, "rate": s / n, "ci95": [0.1, 0.7]}


def test_agents_table_prints_each_agent_per_task(tmp_path, capsys):
    summary = {"ref": {"overall": _rate(5, 12), "by_task": {"grasp": _rate(4, 6), "pick": _rate(1, 6)}},
               "expert": {"overall": _rate(12, 12), "by_task": {"grasp": _rate(6, 6), "pick": _rate(6, 6)}}}
    (tmp_path / "E").mkdir()
    (tmp_path / "E" / "results.json").write_text(json.dumps({"summary": summary}))
    _script().agents_table([str(tmp_path / "E")])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| evaluation | agent | success (95% interval) | grasp | pick |"
    assert lines[2] == "| `E` | ref | 5/12 (10-70%) | 4/6 | 1/6 |"
    assert lines[3] == "| `E` | expert | 12/12 (10-70%) | 6/6 | 6/6 |"
