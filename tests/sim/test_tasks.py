import numpy as np
import pytest

from daa.sim.tasks import GROUPS, get_task
from daa.sim.variations import Variation


@pytest.mark.parametrize("name", list(GROUPS))
def test_sampled_episode_is_reproducible_and_its_instruction_is_a_template(name):
    group = get_task(name)
    a = group.sample(np.random.default_rng(5), Variation())
    b = group.sample(np.random.default_rng(5), Variation())
    assert a.instruction == b.instruction
    assert all(np.allclose(a.poses[k][0], b.poses[k][0]) for k in a.poses)
    templates = group.instructions()
    for seed in range(20):
        assert group.sample(np.random.default_rng(seed), Variation()).instruction in templates


def test_there_are_over_a_hundred_distinct_instructions():
    assert sum(len(get_task(n).instructions()) for n in GROUPS) > 100


def test_novel_objects_never_appear_in_the_training_set():
    from daa.sim.objects import NOVEL_COLOURS, NOVEL_SHAPES, sample_small_object

    for seed in range(200):
        obj = sample_small_object(np.random.default_rng(seed), "train")
        assert obj.shape not in NOVEL_SHAPES and obj.colour not in NOVEL_COLOURS
        novel = sample_small_object(np.random.default_rng(seed), "novel")
        assert novel.shape in NOVEL_SHAPES or novel.colour in NOVEL_COLOURS


def test_bottle_goals_split_about_evenly_and_upright_bottles_lie_on_their_side():
    from daa.geometry import matrix_from_quat
    from daa.sim.objects import COLOURS
    from daa.sim.scene import TABLE_TOP_Z
    from daa.sim.tasks.base import ARM_PHRASES
    from daa.sim.tasks.bottle import UPRIGHT_TEMPLATES

    group = get_task("bottle")
    bottles = [f"{w}{c} bottle" for c in COLOURS for w in ("", "tall ", "short ")]
    arms = [p for side in ARM_PHRASES.values() for p in side]
    upright_instructions = {t.format(bottle=b, arm=a) for t in UPRIGHT_TEMPLATES for b in bottles for a in arms}
    specs = [group.sample(np.random.default_rng(seed), Variation()) for seed in range(200)]
    assert all(s.extra["goal"] in ("knock", "upright") for s in specs)
    assert 70 < sum(s.extra["goal"] == "upright" for s in specs) < 130
    for s in specs:
        b, (pos, quat) = s.objects["bottle"], s.poses["bottle"]
        axis = matrix_from_quat(quat)[:, 2]
        upright = s.extra["goal"] == "upright"
        assert (s.instruction in upright_instructions) == upright
        if upright:  # lying on its side
            assert abs(axis[2]) < 1e-6 and abs(pos[2] - (TABLE_TOP_Z + b["radius"])) < 0.002
        else:
            assert axis[2] > 0.999 and abs(pos[2] - (TABLE_TOP_Z + b["half_height"])) < 0.002
