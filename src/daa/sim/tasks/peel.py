"""peel (banana-peeling analogue): one arm holds a fruit steady while the other grasps the
tab of a flexible strip lying along it and peels the strip off, up and back over its root.

The strip is a chain of thin links joined by hinges with dry friction (the peel's
adhesion), rooted at the fruit's middle; a tab stands on its free end.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from daa.sim.experts import Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.tasks import holding
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction
from daa.sim.tasks.common import close_across_x

FRUIT_HALF = (0.025, 0.12, 0.018)
"""The fruit lies along its local y; +y points to the holder."""
LINKS, LINK_HALF = 5, (0.016, 0.011, 0.0015)
"""The strip: LINKS links end to end from the fruit's middle towards -y (the puller)."""
TAB_HALF = (0.008, 0.006, 0.014)
"""The pull tab standing on the strip's free end; the puller closes across its x faces."""
HINGE_FRICTION = 0.08
"""Dry friction of each hinge (N m): the strip's adhesion. Peeling the first links takes
about 3 N at the tab, more than the fruit's weight and sliding friction."""
HOLD_AT = 0.08
"""The holder grips the fruit this far (m) from its middle, at its own end."""
PEELED_HEIGHT = 0.015
"""Success: every link but the root one lifted at least this far (m) above the fruit's top."""
MAX_FRUIT_SHIFT = 0.01
"""How far (m) the fruit may move on the table while it is peeled."""
NOUNS = ("banana", "fruit", "log")

TEMPLATES = (
    "hold the {fruit} with the {holder} and peel the {strip} off with the {puller}",
    "peel the {strip} from the {fruit}: the {holder} keeps it still, the {puller} pulls the tab",
    "with the {puller}, pull the {strip} off the {fruit} while the {holder} holds it",
    "keep the {fruit} steady with the {holder} and strip off its {strip}",
    "use both arms to peel the {fruit}: the {holder} holds, the {puller} peels the {strip}",
)


def link_joint(i: int) -> str:
    return f"fruit_peel{i}_hinge"


class Peel(TaskGroup):
    name = "peel"
    description = "one arm holds a fruit steady, the other peels a flexible strip off it by its tab"

    def sample(self, rng, variation) -> EpisodeSpec:
        fruit = holding.sample_body(rng, variation, FRUIT_HALF[2])
        fruit_colour, strip_colour = fruit.colours
        noun = str(rng.choice(NOUNS))
        instruction = str(rng.choice(TEMPLATES)).format(
            fruit=f"{fruit_colour} {noun}", strip=f"{strip_colour} strip",
            **holding.arm_words(rng, fruit.holder))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"fruit": {"colour": fruit_colour, "strip": strip_colour, "noun": noun}},
            poses={"fruit": fruit.pose}, extra={"holder": fruit.holder},
        )

    def build_objects(self, spec):
        colours = spec.objects["fruit"]
        fruit = holding.slippery_box("fruit", FRUIT_HALF, colours["colour"])
        strip_rgba = " ".join(f"{v:g}" for v in rgba(colours["strip"]))
        parent = fruit.get_obj()
        for i in range(LINKS):
            # link 0's root edge at the fruit's middle; each next link beyond the last's -y edge
            pos = (f"0 {-LINK_HALF[1]:g} {FRUIT_HALF[2] + LINK_HALF[2] + 0.0005:g}" if i == 0
                   else f"0 {-2 * LINK_HALF[1]:g} 0")
            link = ET.SubElement(parent, "body", name=f"fruit_peel{i}", pos=pos)
            # hinge at the link's +y edge (towards the root), axis across the strip
            ET.SubElement(link, "joint", name=link_joint(i), type="hinge", axis="1 0 0",
                          pos=f"0 {LINK_HALF[1]:g} 0", frictionloss=f"{HINGE_FRICTION:g}",
                          solreffriction="0.004 1", damping="0.002", armature="0.0001")
            shape = dict(type="box", size=" ".join(f"{v:g}" for v in LINK_HALF), pos="0 0 0")
            ET.SubElement(link, "geom", name=f"fruit_peel{i}_g", group="0", density="600", friction="1.5 0.01 0.001",
                          rgba=strip_rgba, **shape)
            ET.SubElement(link, "geom", name=f"fruit_peel{i}_vis", group="1", contype="0", conaffinity="0",
                          mass="0", rgba=strip_rgba, **shape)
            parent = link
        tab = dict(type="box", size=" ".join(f"{v:g}" for v in TAB_HALF),
                   pos=f"0 {-LINK_HALF[1] + TAB_HALF[1]:g} {LINK_HALF[2] + TAB_HALF[2]:g}")
        ET.SubElement(parent, "geom", name="fruit_tab", group="0", density="300", friction="1.5 0.01 0.001",
                      rgba=strip_rgba, **tab)
        ET.SubElement(parent, "geom", name="fruit_tab_vis", group="1", contype="0", conaffinity="0", mass="0",
                      rgba=strip_rgba, **tab)
        return {"fruit": fruit}

    def success(self, scene) -> bool:
        pos, R = scene.body_pose("fruit")
        top = pos[2] + FRUIT_HALF[2]
        peeled = all(scene.geom_position(f"fruit_peel{i}_g")[2] > top + PEELED_HEIGHT for i in range(1, LINKS))
        still = np.linalg.norm(pos[:2] - scene.spec.poses["fruit"][0][:2]) < MAX_FRUIT_SHIFT
        return bool(peeled and still and R[2, 2] > 0.97)

    def make_expert(self, view, rng):
        return PeelExpert(view, rng)

    def instructions(self) -> set[str]:
        fruits = [f"{c} {n}" for c in COLOURS for n in NOUNS]
        return every_instruction(TEMPLATES, holding.ARM_SLOTS, fruit=fruits, strip=[f"{c} strip" for c in COLOURS])


class PeelExpert(holding.HoldingExpert):
    """Holder: grasp the fruit across its width at its own end and keep still. Puller: grasp
    the tab, lift it, then carry it up and back over the strip's root; both let go."""

    def attention_points(self):
        scene = self.view.scene
        pos, R = scene.body_pose("fruit")
        top = np.array([0.0, 0.0, FRUIT_HALF[2]])
        return {"hold": pos + HOLD_AT * R[:, 1] + top, "tab": scene.geom_position("fruit_tab"),
                "root": pos + top}

    def plan(self):
        scene = self.view.scene
        holder, puller = self.holder, self.puller

        def tab_grasp(height: float, opening: float):
            def targets():
                tab = scene.geom_position("fruit_tab") + self.jitter(0.001)
                tab[2] += 0.004 + height
                return {puller: (tab, close_across_x(scene.body_pose("fruit")[1]), opening)}
            return targets

        def peel_to(along: float, up: float):
            """The tab to `along` (m, the fruit's local y from its middle) and `up` above its top."""
            def targets():
                pos, R = scene.body_pose("fruit")
                p, R_p, g = self.command[puller]
                site_above_tab = scene.eef_pose(puller)[0] - scene.geom_position("fruit_tab")
                goal = pos + along * R[:, 1] + np.array([0.0, 0.0, FRUIT_HALF[2] + up]) + site_above_tab
                return {puller: (goal, R_p, g), holder: self.command[holder]}
            return targets

        strip = 2 * LINKS * LINK_HALF[1]
        return [
            *self.take_hold(holder, self.hold_grasp("fruit", HOLD_AT), "hold", what="fruit"),
            *self.take_hold(puller, tab_grasp, "tab", what="tab"),
            Phase("peel up", self.duration(8), "root", peel_to(-0.8 * strip, 0.5 * strip), local=True),
            Phase("peel back", self.duration(12), "root", peel_to(-0.1 * strip, 0.9 * strip), local=True),
            Phase("release", 3, "root", self.stay(("left", "right"), 1.0), local=True),
            Phase("retreat", self.duration(5), "root", self.let_go_and_rise()),
        ]
