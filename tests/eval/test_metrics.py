import math

import pytest

from daa.errors import ConfigError
from daa.eval.metrics import (
    VARIATION_KEYS,
    EpisodeResult,
    group_rates,
    paired,
    sign_test,
    summarize,
    wilson_interval,
)
from daa.sim.variations import Variation


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        # Reference values (Newcombe 1998, Table I; and the closed forms at 0 and n).
        (8, 10, 0.4902, 0.9433),
        (5, 10, 0.2366, 0.7634),
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (81, 263, 0.2553, 0.3662),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_interval_matches_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)


def test_wilson_interval_without_trials_is_uninformative():
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_wilson_interval_rejects_more_successes_than_trials():
    with pytest.raises(ConfigError, match="3 of 2"):
        wilson_interval(3, 2)


def _ep(agent="daa", task="grasp_cube", success=True, **kw):
    kw.setdefault("task_group", "grasp")
    variation = Variation(**{k: kw.pop(k) for k in VARIATION_KEYS if k in kw})
    return EpisodeResult(agent=agent, task=task, seed=kw.pop("seed", 0), success=success, steps=10,
                         variation=variation, **kw)


def test_group_rates_counts_per_value_in_first_seen_order():
    rs = [_ep(lighting="difficult", success=False), _ep(lighting="easy"), _ep(lighting="difficult")]
    rates = group_rates(rs, "lighting")
    assert list(rates) == ["difficult", "easy"]
    assert (rates["difficult"].successes, rates["difficult"].trials) == (1, 2)


def test_group_rates_rejects_unknown_key():
    with pytest.raises(ConfigError, match="colour"):
        group_rates([_ep()], "colour")


def test_summary_gives_rate_interval_latency_and_mode_share_per_agent():
    rs = [
        _ep(local_steps=4, latency_s=0.5),
        _ep(success=False, local_steps=6, latency_s=0.5),
        _ep(agent="expert"),
    ]
    s = summarize(rs)
    assert set(s) == {"daa", "expert"}
    daa = s["daa"]
    assert daa["overall"]["successes"] == 1 and daa["overall"]["trials"] == 2
    assert daa["overall"]["ci95"] == pytest.approx(list(wilson_interval(1, 2)))
    assert daa["mean_latency_ms_per_step"] == pytest.approx(50.0)
    assert daa["mode_share"]["local"] == pytest.approx(0.5)
    assert daa["by_task_group"]["grasp"]["trials"] == 2
    assert math.isclose(s["expert"]["overall"]["rate"], 1.0)


def test_episode_result_round_trips_and_rejects_unknown_fields():
    e = _ep(extra={"objects": ["red cube"]})
    assert EpisodeResult.from_dict(e.to_dict()) == e
    with pytest.raises(ConfigError, match="bogus"):
        EpisodeResult.from_dict({**e.to_dict(), "bogus": 1})


def test_paired_counts_gains_and_losses_on_the_same_episodes_only():
    def ep(agent, seed, success, lighting="easy"):
        return _ep(agent, "grasp", success, seed=seed, lighting=lighting)

    a = [ep("a", 1, True), ep("a", 2, False), ep("a", 3, False), ep("a", 4, True, "difficult")]
    b = [ep("b", 1, False), ep("b", 2, True), ep("b", 3, True), ep("b", 4, False, "easy")]
    pair = paired(a, b)  # seed 4 ran in another lighting: not the same episode
    assert (pair.episodes, pair.gained, pair.lost) == (3, 2, 1)
    assert pair.p == sign_test(2, 1) == 1.0
    assert sign_test(11, 4) == pytest.approx(0.1185, abs=1e-4)  # the fixation hold's 108 seeds
    assert sign_test(0, 0) == 1.0
