import numpy as np
import pytest

from daa.sim.tasks import GROUPS, get_task


@pytest.mark.parametrize("name", list(GROUPS))
def test_sampled_episode_is_reproducible_and_its_instruction_is_a_template(name):
    group = get_task(name)
    a = group.sample(np.random.default_rng(5), "easy", "green", "train")
    b = group.sample(np.random.default_rng(5), "easy", "green", "train")
    assert a.instruction == b.instruction
    assert all(np.allclose(a.poses[k][0], b.poses[k][0]) for k in a.poses)
    templates = group.instructions()
    for seed in range(20):
        assert group.sample(np.random.default_rng(seed), "easy", "green", "train").instruction in templates


def test_there_are_over_a_hundred_distinct_instructions():
    assert sum(len(get_task(n).instructions()) for n in GROUPS) > 100


def test_novel_objects_never_appear_in_the_training_set():
    from daa.sim.objects import NOVEL_COLOURS, NOVEL_SHAPES, sample_small_object

    for seed in range(200):
        obj = sample_small_object(np.random.default_rng(seed), "train")
        assert obj.shape not in NOVEL_SHAPES and obj.colour not in NOVEL_COLOURS
        novel = sample_small_object(np.random.default_rng(seed), "novel")
        assert novel.shape in NOVEL_SHAPES or novel.colour in NOVEL_COLOURS
