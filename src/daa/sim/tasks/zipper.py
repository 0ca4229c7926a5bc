"""zipper (pencil-case analogue): one arm holds a case steady while the other pulls the
slider of its zipper along the track to the far end.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from daa.sim.experts import Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.tasks import holding
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction
from daa.sim.tasks.common import add_box, close_across_x

CASE_HALF = (0.03, 0.13, 0.02)
"""The case lies along its local y, between the arms (m)."""
TAB_HALF = (0.010, 0.014, 0.022)
"""The slider's tab, standing on the case's top; the puller closes across its x faces."""
HOLD_AT = 0.10
"""The holder grips the case this far (m) from its centre, at its own end."""
SLIDER_START, SLIDER_END = -0.005, -0.11
"""Slider travel along the case (m, towards the puller's end; the joint's stop is at the end)."""
DONE_AT = -0.09
"""Success once the slider is at least this far along (m): 8.5 of the 10.5 cm of travel."""
SLIDER_FRICTION = 4.0
"""Dry friction of the slide (N): more than the case's own sliding friction on the table
(about 0.55 N at `holding.SLIDE_FRICTION`, a fabric case), so pulling an unheld case
drags it along."""
MAX_CASE_SHIFT = 0.005
"""How far (m) the case may move on the table while the slider is pulled."""
NOUNS = ("pencil case", "pouch", "zip bag")

TEMPLATES = (
    "hold the {case} with the {holder} and pull its zipper open with the {puller}",
    "open the zipper of the {case}: keep it still with the {holder}, slide the tab with the {puller}",
    "with the {puller}, pull the {case}'s zipper to the end while the {holder} holds it",
    "unzip the {case}, holding it down with the {holder}",
    "use both arms to open the {case}: the {holder} holds, the {puller} pulls the zipper",
)


def slider_offset(scene) -> float:
    """The slider's position along the case (m, local y; negative towards the puller)."""
    return SLIDER_START + scene.joint_position("case_slider_joint")


def tab_position(scene) -> np.ndarray:
    """World position of the tab's centre."""
    pos, R = scene.body_pose("case")
    return pos + R @ np.array([0.0, slider_offset(scene), CASE_HALF[2] + TAB_HALF[2]])


class Zipper(TaskGroup):
    name = "zipper"
    description = "one arm holds a pencil case steady, the other pulls its zipper's slider to the end"

    def sample(self, rng, variation) -> EpisodeSpec:
        # the case's local +y points to the holder, so the slider travels towards the puller
        case = holding.sample_body(rng, variation, CASE_HALF[2])
        case_colour, tab_colour = case.colours
        noun = str(rng.choice(NOUNS))
        instruction = str(rng.choice(TEMPLATES)).format(
            case=f"{case_colour} {noun}", **holding.arm_words(rng, case.holder))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"case": {"colour": case_colour, "tab": tab_colour, "noun": noun}},
            poses={"case": case.pose}, extra={"holder": case.holder},
        )

    def build_objects(self, spec):
        colours = spec.objects["case"]
        case = holding.slippery_box("case", CASE_HALF, colours["colour"])
        slider = ET.SubElement(case.get_obj(), "body", name="case_slider",
                               pos=f"0 {SLIDER_START:g} {CASE_HALF[2] + TAB_HALF[2]:g}")
        lo, hi = SLIDER_END - SLIDER_START, 0.0
        ET.SubElement(slider, "joint", name="case_slider_joint", type="slide", axis="0 1 0", limited="true",
                      range=f"{lo:g} {hi:g}", frictionloss=f"{SLIDER_FRICTION:g}", solreffriction="0.004 1",
                      damping="2", armature="0.01")
        add_box(slider, "case_tab", (0, 0, 0), TAB_HALF, rgba(colours["tab"]), density="300",
                friction="1.5 0.01 0.001", solref="0.01 1", solimp="0.95 0.99 0.001")
        return {"case": case}

    def success(self, scene) -> bool:
        pos, _ = scene.body_pose("case")
        still = np.linalg.norm(pos[:2] - scene.spec.poses["case"][0][:2]) < MAX_CASE_SHIFT
        return bool(slider_offset(scene) < DONE_AT and still)

    def make_expert(self, view, rng):
        return ZipperExpert(view, rng)

    def instructions(self) -> set[str]:
        cases = [f"{c} {n}" for c in COLOURS for n in NOUNS]
        return every_instruction(TEMPLATES, holding.ARM_SLOTS, case=cases)


class ZipperExpert(holding.HoldingExpert):
    """Holder: grasp the case across its width at its own end and keep still. Puller: grasp
    the slider's tab, then pull it along the track to the far end; both let go."""

    def attention_points(self):
        scene = self.view.scene
        pos, R = scene.body_pose("case")
        top = np.array([0.0, 0.0, CASE_HALF[2]])
        return {"hold": pos + HOLD_AT * R[:, 1] + top,
                "tab": tab_position(scene),
                "end": pos + SLIDER_END * R[:, 1] + top}

    def plan(self):
        scene = self.view.scene
        holder, puller = self.holder, self.puller

        def tab_grasp(height: float, opening: float):
            def targets():
                tab = tab_position(scene) + self.jitter(0.001)
                R_case = scene.body_pose("case")[1]
                tab[2] += 0.006 + height  # high: the closing fingertips sweep ~13 mm down, clear of the case
                # across the track: the pads hold the tab by friction (closed along the track,
                # the leading finger's linkage folded back and the tab slipped out, 4 of 8)
                return {puller: (tab, close_across_x(R_case), opening)}
            return targets

        def pull():
            pos, R = scene.body_pose("case")
            p, R_p, g = self.command[puller]
            travel = SLIDER_END - 0.003 - slider_offset(scene)  # just past the stop
            goal = p + travel * R[:, 1]
            # at the height the hand is, not the one commanded: pressing down on the tab
            # pressed the case onto the table, and then it stayed put even unheld
            goal[2] = scene.eef_pose(puller)[0][2]
            return {puller: (goal, R_p, g), holder: self.command[holder]}

        return [
            *self.take_hold(holder, self.hold_grasp("case", HOLD_AT), "hold", what="case"),
            *self.take_hold(puller, tab_grasp, "tab", what="tab"),
            Phase("pull", self.duration(14), "end", pull, local=True),
            Phase("settle pull", 4, "end", self.stay(), local=True),  # the arm lags its command
            Phase("release", 3, "end", self.stay(("left", "right"), 1.0), local=True),
            Phase("retreat", self.duration(5), "end", self.let_go_and_rise(0.08)),
        ]
