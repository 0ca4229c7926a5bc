"""What the cloth groups share: the pinch that ties a vertex to closed fingers."""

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
