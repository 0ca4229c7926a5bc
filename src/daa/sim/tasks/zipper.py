"""zipper (pencil-case analogue): one arm holds a case steady while the other pulls the
slider of its zipper along the track to the far end.

Outline shared by every task group: placement ranges, language templates, sample /
build_objects / success, then the expert.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, NOVEL_COLOURS, TRAIN_COLOURS
from daa.sim.scene import table_top
from daa.sim.tasks.base import OTHER_ARM, EpisodeSpec, TaskGroup, arm_phrase, arm_phrase_pairs
from daa.sim.tasks.common import add_box, close_across_x, end_grasp, slippery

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
(CASE_FRICTION), so pulling an unheld case drags it along."""
CASE_FRICTION = 0.3
"""A fabric case slides easily on the table (its geom's priority makes this the friction
of all its contacts): about 0.55 N moves it."""
MAX_CASE_SHIFT = 0.005
"""How far (m) the case may move on the table while the slider is pulled."""
CASE_X, CASE_Y, CASE_YAW = (-0.10, -0.02), (-0.03, 0.03), 0.2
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
        table_z = table_top(variation)
        palette = TRAIN_COLOURS if variation.object_set == "train" else NOVEL_COLOURS
        holder = str(rng.choice(("left", "right")))
        case_colour, tab_colour = (str(c) for c in rng.choice(palette, 2, replace=len(palette) < 2))
        case = np.array([rng.uniform(*CASE_X), rng.uniform(*CASE_Y), table_z + CASE_HALF[2] + 0.001])
        # the case's local +y points to the holder, so the slider travels towards the puller
        yaw = float(rng.uniform(-CASE_YAW, CASE_YAW)) + (0.0 if holder == "left" else np.pi)
        noun = str(rng.choice(NOUNS))
        instruction = str(rng.choice(TEMPLATES)).format(
            case=f"{case_colour} {noun}", holder=arm_phrase(rng, holder), puller=arm_phrase(rng, OTHER_ARM[holder]))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"case": {"colour": case_colour, "tab": tab_colour, "noun": noun}},
            poses={"case": (case, np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]))},
            extra={"holder": holder},
        )

    def build_objects(self, spec):
        colours = spec.objects["case"]
        case = BoxObject(name="case", size=CASE_HALF, rgba=(*COLOURS[colours["colour"]], 1.0), density=300.0,
                         solref=(0.01, 1.0), solimp=(0.95, 0.99, 0.001))
        slippery(case, CASE_FRICTION)
        slider = ET.SubElement(case.get_obj(), "body", name="case_slider",
                               pos=f"0 {SLIDER_START:g} {CASE_HALF[2] + TAB_HALF[2]:g}")
        lo, hi = SLIDER_END - SLIDER_START, 0.0
        ET.SubElement(slider, "joint", name="case_slider_joint", type="slide", axis="0 1 0", limited="true",
                      range=f"{lo:g} {hi:g}", frictionloss=f"{SLIDER_FRICTION:g}", solreffriction="0.004 1",
                      damping="2", armature="0.01")
        add_box(slider, "case_tab", (0, 0, 0), TAB_HALF, (*COLOURS[colours["tab"]], 1.0), density="300",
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
        return {t.format(case=c, holder=h, puller=p)
                for t, c, (h, p) in itertools.product(TEMPLATES, cases, arm_phrase_pairs())}


class ZipperExpert(Expert):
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
        holder = self.view.spec.extra["holder"]
        puller = OTHER_ARM[holder]

        def hold_grasp(height: float, opening: float):
            def targets():
                goal, R = end_grasp(*scene.body_pose("case"), HOLD_AT, height, self.table_top)
                return {holder: (goal + self.jitter(0.001) * np.array([1.0, 1.0, 0.0]), R, opening)}
            return targets

        def tab_grasp(height: float, opening: float):
            def targets():
                tab = tab_position(scene) + self.jitter(0.001)
                R_case = scene.body_pose("case")[1]
                tab[2] += 0.006 + height  # high: the closing fingertips sweep ~13 mm down, clear of the case
                # across the track: the pads hold the tab by friction (closed along the track,
                # the leading finger's linkage folded back and the tab slipped out, 4 of 8)
                return {puller: (tab, close_across_x(R_case), opening)}
            return targets

        hold = self.stay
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
            Phase("approach case", self.duration(13), "hold", hold_grasp(0.08, 1.0)),
            Phase("pre-grasp case", self.duration(6), "hold", hold_grasp(0.0, 1.0), local=True),
            Phase("settle case", 2, "hold", hold(), local=True),
            Phase("grasp case", self.duration(4, 0.1), "hold", hold((holder,), 0.0), local=True),
            Phase("secure case", 3, "hold", hold(), local=True),
            Phase("approach tab", self.duration(13), "tab", tab_grasp(0.08, 1.0)),
            Phase("pre-grasp tab", self.duration(6), "tab", tab_grasp(0.0, 1.0), local=True),
            Phase("settle tab", 2, "tab", hold(), local=True),
            Phase("grasp tab", self.duration(4, 0.1), "tab", hold((puller,), 0.0), local=True),
            Phase("secure tab", 3, "tab", hold(), local=True),
            Phase("pull", self.duration(14), "end", pull, local=True),
            Phase("settle pull", 4, "end", hold(), local=True),  # the arm lags its command
            Phase("release", 3, "end", hold(("left", "right"), 1.0), local=True),
            Phase("retreat", self.duration(5), "end", self.let_go_and_rise(0.08)),
        ]
