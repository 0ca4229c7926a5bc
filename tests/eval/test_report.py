import json

import pytest

from daa.errors import DatasetError
from daa.eval.metrics import EpisodeResult
from daa.eval.report import render_report
from daa.eval.results import load_results, save_results
from daa.sim.variations import Variation


def _synthetic_results() -> list[EpisodeResult]:
    out = []
    seed = 0
    for agent, p_success in (("daa", 3), ("expert", 1)):
        for task, group in (("grasp_cube", "grasp"), ("place_plate", "place")):
            for exp, key, values in (
                ("default", None, ("easy",)),
                ("lighting", "lighting", ("easy", "medium", "difficult")),
                ("background", "background", ("green", "yellow", "complex", "gray")),
            ):
                for value in values:
                    for _ in range(4):
                        seed += 1
                        kw = {"variation": Variation(**{key: value})} if key else {}
                        out.append(
                            EpisodeResult(
                                agent=agent, task=task, task_group=group, seed=seed,
                                success=(seed % (p_success + 1)) == 0, steps=20,
                                local_steps=5, experiment=exp, latency_s=0.2, **kw,
                            )
                        )
    return out


def test_report_from_synthetic_results_has_tables_charts_and_headline(tmp_path):
    results = _synthetic_results()
    save_results(tmp_path, results, {"run": "runs/x", "episodes_per_task": 4})
    path = render_report(tmp_path)
    text = path.read_text()
    daa = [r for r in results if r.agent == "daa"]
    wins = sum(r.success for r in daa)
    assert f"**{wins} of {len(daa)}**" in text
    assert "scripted expert" in text
    for section in ("Per task group", "Robustness to lighting", "Robustness to the tablecloth"):
        assert section in text
    assert "| difficult |" in text and "| gray |" in text
    for fig in ("task_group", "lighting", "background"):
        png = tmp_path / "figures" / f"{fig}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{fig}.png" in text
    assert "objects" not in [p.stem for p in (tmp_path / "figures").iterdir()]


def test_report_links_videos_of_successes_and_failures(tmp_path):
    results = _synthetic_results()[:6]
    (tmp_path / "videos").mkdir()
    for i, r in enumerate(results):
        r.video = f"videos/ep{i}.mp4"
        if i != 1:
            (tmp_path / r.video).write_bytes(b"mp4")
    save_results(tmp_path, results, {})
    text = render_report(tmp_path).read_text()
    assert "successes" in text and "failures" in text
    assert "(videos/ep0.mp4)" in text and "(videos/ep1.mp4)" not in text  # only what is there


def test_a_report_whose_videos_were_not_kept_links_none_and_says_so(tmp_path):
    results = _synthetic_results()[:2]
    for i, r in enumerate(results):
        r.video = f"videos/ep{i}.mp4"
    save_results(tmp_path, results, {})
    text = render_report(tmp_path).read_text()
    assert ".mp4" not in text and "not kept" in text


def test_results_round_trip_with_summary(tmp_path):
    results = _synthetic_results()
    save_results(tmp_path, results, {"seed_base": 7})
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["summary"]["daa"]["overall"]["trials"] == len(results) // 2
    back, meta = load_results(tmp_path)
    assert back == results and meta == {"seed_base": 7}


def test_report_without_results_names_the_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="results.json"):
        render_report(tmp_path)


def test_corrupt_results_file_is_a_dataset_error(tmp_path):
    (tmp_path / "results.json").write_text("{not json")
    with pytest.raises(DatasetError, match="cannot read"):
        load_results(tmp_path)


def test_failure_stages_are_shown_only_beside_the_expert(tmp_path):
    results = _synthetic_results()
    meta = {"run": "runs/x", "image size": "180x320"}
    save_results(tmp_path / "with", results, meta)
    save_results(tmp_path / "without", [r for r in results if r.agent != "expert"], meta)
    assert "Where the failures happen" in render_report(tmp_path / "with").read_text()
    assert "Where the failures happen" not in render_report(tmp_path / "without").read_text()


def test_a_variation_is_paired_with_the_training_condition_on_the_same_seeds(tmp_path):
    from daa.eval.report import against_first

    def episode(seed, cloth, success):
        return EpisodeResult(agent="daa", task="grasp_cube", task_group="grasp", seed=seed, success=success,
                             steps=20, experiment="background", variation=Variation(background=cloth))

    results = [episode(s, "green", True) for s in range(4)] + [episode(s, "gray", s == 3) for s in range(4)]
    results += [episode(9, "gray", True)]  # no green episode on its seed: not paired
    cost = against_first(results, "background", "daa")["gray"]
    assert (cost.episodes, cost.gained, cost.lost) == (4, 0, 3)
    save_results(tmp_path, results, {})
    assert "| gray | 0 / 3, p = 0.25 |" in render_report(tmp_path).read_text()
