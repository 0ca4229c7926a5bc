"""What the groups in which one arm holds a body still while the other works on it share
(zipper's case and its slider, peel's fruit and its strip).

The body lies between the arms along its local y, its +y end towards the holder, who
grips it across its width at that end; the other arm (the puller) works the part at the
other end. The body slides easily on the table, so the work drags it unless it is held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from robosuite.models.objects import BoxObject

from daa.sim.experts import Expert, Targets
from daa.sim.objects import rgba
from daa.sim.scene import table_top
from daa.sim.tasks.base import OTHER_ARM, arm_phrase, yaw_quat
from daa.sim.tasks.common import (
    end_grasp,
    palette,
    place_in,
    sample_arm,
    slippery,
    two_colours,
    yaw_towards,
)
from daa.sim.variations import Variation

BODY_X, BODY_Y, BODY_YAW = (-0.10, -0.02), (-0.03, 0.03), 0.2
"""Ranges of the body's centre (m), in front of both arms, and of its yaw (rad) off
pointing its +y end to the holder."""
SLIDE_FRICTION = 0.3
"""The body's friction (its geoms' priority makes it that of all their contacts): it
slides easily on the table."""
ARM_SLOTS = ("holder", "puller")
"""The instruction slots that name the two arms."""


@dataclass(frozen=True)
class HeldBody:
    """An episode's draws of the held body: who holds it, its colours, where it lies."""

    holder: str
    """The arm that holds the body still (`left` / `right`); the other one works on it."""
    colours: tuple[str, str]
    """The body's colour and its worked part's."""
    position: np.ndarray
    """The body's centre (world)."""
    yaw: float
    """The body's yaw: its local +y points to the holder."""

    @property
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, quaternion w-x-y-z) the body starts at."""
        return self.position, yaw_quat(self.yaw)


def sample_body(rng: np.random.Generator, variation: Variation, half_height: float) -> HeldBody:
    """The holder, the two colours and the body's resting pose (`half_height`: half its height)."""
    holder = sample_arm(rng)
    colours = two_colours(rng, palette(variation))
    position = place_in(rng, BODY_X, BODY_Y, half_height, table_top(variation))
    return HeldBody(holder, colours, position, yaw_towards(rng, holder, BODY_YAW))


def arm_words(rng: np.random.Generator, holder: str) -> dict[str, str]:
    """The phrases that name the holder and the puller in an instruction (`ARM_SLOTS`)."""
    return {"holder": arm_phrase(rng, holder), "puller": arm_phrase(rng, OTHER_ARM[holder])}


def slippery_box(name: str, half: tuple[float, float, float], colour: str) -> BoxObject:
    """The held body: a free box of half extents `half` that slides easily (SLIDE_FRICTION)."""
    body = BoxObject(name=name, size=half, rgba=rgba(colour), density=300.0, solref=(0.01, 1.0),
                     solimp=(0.95, 0.99, 0.001))
    slippery(body, SLIDE_FRICTION)
    return body


class HoldingExpert(Expert):
    """Base of the experts whose holder (`spec.extra["holder"]`) grips the body at its own
    end and keeps still while the puller works."""

    @property
    def holder(self) -> str:
        return self.view.spec.extra["holder"]

    @property
    def puller(self) -> str:
        return OTHER_ARM[self.holder]

    def hold_grasp(self, body: str, along: float) -> Callable[[float, float], Targets]:
        """`at(height, opening)` of `Expert.take_hold` for the holder: across the body `along`
        m from its centre, towards its +y end (jittered in the table plane only)."""
        def at(height: float, opening: float):
            def targets():
                goal, R = end_grasp(*self.view.scene.body_pose(body), along, height, self.table_top)
                return {self.holder: (goal + self.jitter(0.001) * np.array([1.0, 1.0, 0.0]), R, opening)}
            return targets
        return at
