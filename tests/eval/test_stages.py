from daa.eval.metrics import EpisodeResult
from daa.eval.stages import StageSettings, failure_stages, stage_table

S = StageSettings(width=320, height=180)  # half the fovea side: 32 px


def ep(agent, success=False, gaze=(0.5, 0.5), local_eef=((0.0, 0.0, 1.0), (0.5, 0.0, 1.0)),
       held=True, error=None, seed=1):
    extra = {"gaze0": list(gaze), "held": held}
    if local_eef is not None:
        extra |= {"local_at": 5, "eef_at_local": [list(p) for p in local_eef]}
    if error:
        extra["error"] = error
    return EpisodeResult(agent=agent, task="grasp", task_group="grasp", seed=seed, success=success,
                         steps=10, extra=extra)


def stage_of(policy_ep, expert_ep=None):
    rows = failure_stages([policy_ep, expert_ep or ep("expert", success=True)], S)
    row = rows["daa"]["grasp"]
    return next((s for s in ("crash", "gaze", "reach", "grasp", "task") if row[s]), None), row


def test_a_failure_is_put_at_the_first_stage_where_it_parts_from_the_expert():
    assert stage_of(ep("daa", success=True))[0] is None
    assert stage_of(ep("daa", error="SimError: boom"))[0] == "crash"
    assert stage_of(ep("daa", gaze=(0.62, 0.5)))[0] == "gaze"  # 38 px off: outside the fovea
    assert stage_of(ep("daa", gaze=(0.55, 0.5), local_eef=None))[0] == "reach"
    assert stage_of(ep("daa", local_eef=((0.05, 0.0, 1.0), (0.5, 0.0, 1.0))))[0] == "reach"
    assert stage_of(ep("daa", local_eef=((0.02, 0.0, 1.0), (0.5, 0.0, 1.0)), held=False))[0] == "grasp"
    assert stage_of(ep("daa"))[0] == "task"
    # where the expert held nothing either (a knock-over), a missing grasp is no stage
    assert stage_of(ep("daa", held=False), ep("expert", success=True, held=False))[0] == "task"


def test_stage_rows_report_mean_gaze_error_and_switch_distance():
    _, row = stage_of(ep("daa", gaze=(0.55, 0.5), local_eef=((0.01, 0.0, 1.0), (0.5, 0.0, 1.0))))
    assert abs(row["gaze_error_px"] - 16.0) < 1e-6 and abs(row["switch_distance_mm"] - 10.0) < 1e-6
    lines = stage_table({"daa": {"grasp": row}})
    assert "16.0 px" in lines[-1] and "10 mm" in lines[-1]


def test_episodes_pair_with_the_expert_on_the_same_seed_only():
    rows = failure_stages([ep("daa", gaze=(0.9, 0.5), seed=2), ep("expert", success=True, seed=1)], S)
    assert rows["daa"]["grasp"]["gaze"] == 0 and rows["daa"]["grasp"]["gaze_error_px"] is None
