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


def test_paired_table_pools_pairs_of_evaluations_and_counts_what_b_changed(tmp_path, capsys):
    def write(name, agent, outcomes):
        (tmp_path / name).mkdir()
        episodes = [{"agent": agent, "task": t, "seed": s, "experiment": "default", "success": ok}
                    for (t, s), ok in outcomes.items()]
        (tmp_path / name / "results.json").write_text(json.dumps({"episodes": episodes}))

    write("A1", "a", {("grasp", 1): False, ("grasp", 2): True, ("pick", 3): False})
    write("B1", "b", {("grasp", 1): True, ("grasp", 2): True, ("pick", 3): True})
    write("A2", "a0", {("grasp", 4): True})
    write("B2", "b", {("grasp", 4): False})
    _script().paired_table([f"{tmp_path}/A1:a", f"{tmp_path}/B1:b", f"{tmp_path}/A2:a0", f"{tmp_path}/B2:b"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| agent | success (95% interval) | grasp | pick |"
    assert lines[2].startswith("| A: a, a0 | 2/4 (") and lines[2].endswith("| 2/3 | 0/1 |")
    assert lines[3].startswith("| B: b | 3/4 (") and lines[3].endswith("| 2/3 | 1/1 |")
    assert lines[5] == "B against A on the same 4 episodes: 2 gained, 1 lost (two-sided sign test p = 1.00)"


def test_merge_pools_one_agent_over_disjoint_seed_sets_and_refuses_a_repeat(tmp_path):
    import pytest

    from daa.eval.metrics import EpisodeResult
    from daa.eval.results import load_results, save_results

    spec = importlib.util.spec_from_file_location("merge_evaluations", SCRIPT.parent / "merge_evaluations.py")
    merge = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(merge)
    for name, seeds in (("E1", (1, 2)), ("E2", (3,))):
        save_results(tmp_path / name, [EpisodeResult("ref", "grasp", "grasp", s, s != 2, 10,
                                                     video=f"videos/{s}.mp4") for s in seeds],
                     {"image size": "72x128"})
    report = merge.merge(tmp_path / "M", [f"{tmp_path}/E1:ref=daa", f"{tmp_path}/E2:ref=daa"])
    results, _meta = load_results(tmp_path / "M")
    assert [(r.agent, r.seed, r.success) for r in results] == [("daa", 1, True), ("daa", 2, False), ("daa", 3, True)]
    assert results[2].video == "../E2/videos/3.mp4"  # links back into the source folder
    assert "**2 of 3**" in report.read_text()
    with pytest.raises(SystemExit, match="twice"):
        merge.merge(tmp_path / "N", [f"{tmp_path}/E1:ref", f"{tmp_path}/E1:ref"])
    save_results(tmp_path / "E3", [EpisodeResult("ref", t, t, 5, True, 10) for t in ("grasp", "thread")],
                 {"image size": "72x128"})
    merge.merge(tmp_path / "T", [f"{tmp_path}/E3:ref"], tasks=["thread"])
    assert [r.task for r in load_results(tmp_path / "T")[0]] == ["thread"]  # --tasks keeps those only
