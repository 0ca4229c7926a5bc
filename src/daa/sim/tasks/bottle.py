"""bottle: one arm knocks a standing bottle over, or sets a lying bottle upright.

The paper's bottle group has both tasks, one expert each; the goal (`knock` / `upright`)
is drawn per episode and recorded in `EpisodeSpec.extra["goal"]`.
"""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CylinderObject

from daa import geometry
from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import R_DOWN, ROBOT_FOR_ARM, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, arm_phrase, every_instruction
from daa.sim.tasks.common import (
    grasp_height,
    palette,
    place_on_side,
    rot_z,
    rotation_about,
    sample_arm,
    wrap_yaw,
)

RADIUS = (0.022, 0.03)
HALF_HEIGHT = (0.06, 0.085)
GOALS = ("knock", "upright")
TIPPED = np.cos(np.radians(60))
"""Knock succeeds when the bottle's axis is more than 60 degrees from vertical."""
UPRIGHT = np.cos(np.radians(15))
"""Upright succeeds when the bottle's axis is within 15 degrees of vertical ..."""
STANDING_TOL = 0.01
"""... and its centre within this (m) of standing height, i.e. it rests on the table."""

TEMPLATES = (
    "knock over the {bottle} with the {arm}",
    "push the {bottle} down using the {arm}",
    "tip over the {bottle} with the {arm}",
    "with the {arm}, knock down the {bottle}",
    "use the {arm} to topple the {bottle}",
)
UPRIGHT_TEMPLATES = (
    "stand the {bottle} up with the {arm}",
    "set the {bottle} upright using the {arm}",
    "use the {arm} to stand the {bottle} upright",
    "with the {arm}, put the {bottle} upright",
    "turn the {bottle} upright with the {arm}",
)


def lying_quat(yaw: float) -> np.ndarray:
    """Orientation (w, x, y, z) of a cylinder on its side, its axis along heading `yaw`."""
    return geometry.quat_from_matrix(rot_z(yaw) @ rotation_about(np.array([0.0, 1.0, 0.0]), np.pi / 2))


class Bottle(TaskGroup):
    name = "bottle"
    description = "one arm knocks a standing bottle over, or sets a lying one upright"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        # The draws up to the goal are those of the knock-only group, so a seed whose goal
        # is knock gives the episode it gave before upright existed.
        arm = sample_arm(rng)
        colour = str(rng.choice(palette(variation)))
        u = rng.random()
        radius, half = RADIUS[0] + u * (RADIUS[1] - RADIUS[0]), HALF_HEIGHT[0] + u * (HALF_HEIGHT[1] - HALF_HEIGHT[0])
        size_word = "tall" if u >= 0.5 else "short"
        pos = place_on_side(rng, arm, half, table_z, x_range=(-0.1, 0.05))
        bottle = f"{size_word} {colour} bottle" if rng.random() < 0.4 else f"{colour} bottle"
        template = str(rng.choice(TEMPLATES))
        arm_words = arm_phrase(rng, arm)
        goal = str(rng.choice(GOALS))
        quat, extra = np.array([1.0, 0.0, 0.0, 0.0]), {"goal": goal}
        if goal == "upright":
            yaw = float(rng.uniform(-np.pi / 2, np.pi / 2))  # a cylinder's heading repeats every pi
            pos[2] = table_z + radius + 0.001
            quat, extra["yaw"] = lying_quat(yaw), yaw
            template = str(rng.choice(UPRIGHT_TEMPLATES))
        return EpisodeSpec(
            task=self.name, instruction=template.format(bottle=bottle, arm=arm_words), variation=variation, arm=arm,
            objects={"bottle": {"colour": colour, "radius": radius, "half_height": half, "size_word": size_word}},
            poses={"bottle": (pos, quat)}, extra=extra,
        )

    def build_objects(self, spec):
        b = spec.objects["bottle"]
        bottle = CylinderObject(name="bottle", size=(b["radius"], b["half_height"]),
                                rgba=rgba(b["colour"]), density=300.0, friction=(0.8, 0.01, 0.001))
        for geom in bottle.get_obj().iter("geom"):
            if geom.get("group") == "0":
                # Torsional friction (condim 4): a pad touches the cylinder at one contact point,
                # so without it the bottle swings freely about the closing axis in the grasp.
                geom.set("condim", "4")
        return {"bottle": bottle}

    def success(self, scene) -> bool:
        pos, R = scene.body_pose("bottle")
        if scene.spec.extra.get("goal", "knock") == "knock":
            return bool(R[2, 2] < TIPPED)
        standing = abs(pos[2] - (scene.table_top + scene.spec.objects["bottle"]["half_height"])) < STANDING_TOL
        return bool(abs(R[2, 2]) > UPRIGHT and standing and not scene.is_grasping(scene.spec.arm, "bottle"))

    def make_expert(self, view, rng):
        if view.spec.extra.get("goal", "knock") == "upright":
            return UprightExpert(view, rng)
        return BottleExpert(view, rng)

    def instructions(self) -> set[str]:
        bottles = [f"{w}{c} bottle" for c in COLOURS for w in ("", "tall ", "short ")]
        return every_instruction(TEMPLATES + UPRIGHT_TEMPLATES, "arm", bottle=bottles)


class BottleExpert(Expert):
    """Close the gripper, come down behind the bottle, push through its upper part, retreat."""

    def attention_points(self):
        pos, R = self.view.scene.body_pose("bottle")
        half = self.view.spec.objects["bottle"]["half_height"]
        return {"bottle": pos + R[:, 2] * half * 0.6, "fall": pos + np.array([2 * half, 0.0, 0.0])}

    def plan(self):
        arm = self.view.spec.arm
        b = self.view.spec.objects["bottle"]
        base = self.view.spec.poses["bottle"][0]
        push_z = self.table_top + 2 * b["half_height"] * 0.75
        behind = base - np.array([b["radius"] + 0.045, 0.0, 0.0])

        def at(point, opening=0.0):
            def targets():
                return {arm: (np.asarray(point, float) + self.jitter(0.002), R_DOWN, opening)}
            return targets

        return [
            Phase("approach", self.duration(14), "bottle", at(behind + np.array([0, 0, push_z - base[2] + 0.08]))),
            Phase("descend", self.duration(6), "bottle", at(behind + np.array([0, 0, push_z - base[2]])), local=True),
            Phase("push", self.duration(8), "fall", at(base + np.array([0.12, 0, push_z - base[2]])), local=True),
            Phase("retreat", self.duration(5), "fall", at(base + np.array([0.06, 0, push_z - base[2] + 0.12]))),
        ]


class UprightExpert(Expert):
    """Grasp a lying bottle across its middle from above, lift it, turn the gripper 90
    degrees about the closing axis so the bottle stands, lower it, let go, back away."""

    LIFT = 0.11
    """Lift (m) before turning: more than the longest half-height less the smallest radius,
    so the lower end clears the table while it swings down."""
    DROP = 0.004
    """Height (m) of the bottle's bottom above the table when the fingers open."""
    BACK_OFF = 0.10
    """How far (m) the gripper backs away from the standing bottle along its approach axis."""
    PAD_RAISE = 0.005
    """Grip-site height (m) above `grasp_height`: the pads still straddle the bottle's
    equator, and the fingertips, which sweep ~8 mm lower as they close on it, keep clear of the table."""

    def attention_points(self):
        pos = self.view.scene.body_pose("bottle")[0]
        start = self.view.spec.poses["bottle"][0]
        return {"bottle": pos, "stand": np.array([start[0], start[1], self.table_top])}

    def plan(self):
        arm = self.view.spec.arm
        scene = self.view.scene
        half = self.view.spec.objects["bottle"]["half_height"]

        def grasp_pose(height: float, opening: float):
            def targets():
                pos, R = scene.body_pose("bottle")
                axis = R[:, 2]
                # fingers close along rot_z(yaw) @ y: perpendicular to the axis when yaw is its heading
                yaw = wrap_yaw(float(np.arctan2(axis[1], axis[0])), np.pi)
                goal = pos + self.jitter(0.0015)
                goal[2] = grasp_height(pos[2], self.table_top) + height + self.PAD_RAISE
                return {arm: (goal, rot_z(yaw) @ R_DOWN, opening)}
            return targets

        wrist = f"robot{ROBOT_FOR_ARM[arm]}_wrist_2_joint"

        def wrist_joint() -> np.ndarray:
            return scene.joint_anchor(wrist)

        def holding(centre_goal: np.ndarray, R_goal: np.ndarray) -> np.ndarray:
            """Site position that puts the held bottle's centre at `centre_goal` with the
            gripper at `R_goal`, from where the bottle sits in the real (lagging) fingers;
            the current target if the bottle is not in the hand (a failed grasp)."""
            site, R_site = scene.eef_pose(arm)
            offset = scene.body_pose("bottle")[0] - site
            if np.linalg.norm(offset) > 0.05:
                return self.command[arm][0]
            return centre_goal - R_goal @ (R_site.T @ offset)

        def turn():
            # A quarter turn about the closing axis, through the bottle's centre, in the
            # direction that swings the arm's second wrist joint up: the other way folds it
            # down onto the table (on a top-down grip it sits 10 cm behind the flange).
            _, R, g = self.command[arm]
            centre = scene.body_pose("bottle")[0]
            closing, wrist = R[:, 0], wrist_joint() - centre
            angle = max((np.pi / 2, -np.pi / 2), key=lambda a: float((rotation_about(closing, a) @ wrist)[2]))
            R_goal = rotation_about(closing, angle) @ R
            return {arm: (holding(centre, R_goal), R_goal, g)}

        def lower():
            # Straighten the bottle if it tilted in the grasp, then set its bottom DROP above the table.
            _, R, g = self.command[arm]
            centre, Rb = scene.body_pose("bottle")
            axis = R @ (scene.eef_pose(arm)[1].T @ Rb[:, 2])  # the bottle's axis once the arm is at R
            axis = axis if axis[2] >= 0 else -axis
            tilt = float(np.arccos(np.clip(axis[2], -1.0, 1.0)))
            R_goal = R
            if 1e-4 < tilt < np.radians(30):
                R_goal = rotation_about(np.cross(axis, [0.0, 0.0, 1.0]), tilt) @ R
            goal = np.array([centre[0], centre[1], self.table_top + half + self.DROP])
            goal[:2] += self.jitter(0.001)[:2]
            return {arm: (holding(goal, R_goal), R_goal, g)}

        def loosen():
            # Relax the squeeze before opening: opened at once, the pads' stored push throws
            # the bottle along the (now horizontal) approach axis.
            p, R, _ = self.command[arm]
            return {arm: (p, R, scene.gripper_opening(arm) + 0.02)}

        def retreat():
            p, R, g = self.command[arm]
            return {arm: (p - self.BACK_OFF * R[:, 2], R, g)}

        return [
            # a slower approach than grasp's: the wrist turns up to 90 degrees on the way
            *self.pick_up(arm, grasp_pose, "bottle", lift=self.LIFT, steps=(15, 7, 5)),
            Phase("turn", self.duration(10), "stand", turn),
            Phase("steady", 2, "stand", self.shift(arm)),
            Phase("lower", self.duration(5), "stand", lower, local=True),
            Phase("loosen", 2, "stand", loosen, local=True),
            Phase("release", 2, "stand", self.shift(arm, opening=1.0), local=True),
            Phase("retreat", self.duration(4), "stand", retreat),
            Phase("up", self.duration(3), "stand", self.shift(arm, 0.08)),
        ]
