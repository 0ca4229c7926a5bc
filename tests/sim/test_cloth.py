"""What the cloth groups share: the pinch that ties a vertex to closed fingers, and the
two-handed swing, labelled local while the cloth is held."""

import numpy as np
import pytest

from daa.sim.tasks import cloth


def test_a_vertex_is_pinched_by_closed_fingers_around_it_until_they_open():
    near, far = 0.5 * cloth.PINCH_REACH, 2 * cloth.PINCH_REACH
    closed, ajar, open_ = 0.36, 0.5 * (cloth.PINCH_CLOSED + cloth.PINCH_OPEN), 1.0
    assert cloth.pinch_state(False, near, closed)
    assert not cloth.pinch_state(False, far, closed)  # closed beside the vertex
    assert not cloth.pinch_state(False, near, open_)  # open fingers over it
    assert not cloth.pinch_state(False, near, ajar)  # not yet closed enough to take hold
    assert cloth.pinch_state(True, far, ajar)  # held: it follows the hand until it opens
    assert not cloth.pinch_state(True, near, open_)


@pytest.mark.parametrize(("group", "seed"), [("fold", 3), ("t-shirt", 153)])
def test_every_frame_from_the_descent_on_is_labelled_local(group, seed):
    """The hands stay in the fovea: frames labelled global while the cloth is held would
    draw reaching noise (`--noise`) there, which raised the fold into a tent (t-shirt: 24
    of 29 kept; fold: 24 of 33). The shirt's seed is one whose hem a cloth without bending
    stiffness left arched 5.4 cm high."""
    from daa.data.schema import DUAL_ACTION
    from daa.sim.experts import run_expert_episode

    frames, _, meta, success = run_expert_episode(group, seed, height=36, width=64, depth=False)
    labels = frames[DUAL_ACTION][:, 0]
    first_local = int(np.argmax(labels == 1))
    assert success and meta.success
    assert first_local > 0 and labels[first_local:].all()
