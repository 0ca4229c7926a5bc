"""gym-aloha's two tasks as daa task groups, with scripted experts written here.

Each group draws an episode's objects with gym-aloha's own samplers from the seed
(`gym_aloha.utils`), and succeeds when gym-aloha's reward reaches its maximum. The
experts follow daa's phase plans (`daa.sim.experts.Expert`): minimum-jerk reaches, the
gaze leading the hand to the object of interest, labels from the fovea rule.
"""

from __future__ import annotations

import numpy as np

from daa import geometry
from daa.sim.aloha.scene import ALOHA_RIG
from daa.sim.experts import Expert, Phase
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction
from daa.sim.variations import Variation


def turn(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    """The rotation by `degrees` about `axis` (a unit vector)."""
    return geometry.matrix_from_rotvec(np.radians(degrees) * np.asarray(axis, float))


FACING = {"left": np.eye(3), "right": np.diag([-1.0, -1.0, 1.0])}
"""Each gripper's rotation at gym-aloha's start pose, levelled: its x axis (the fingers)
points across the table at the other arm."""
PITCH = 60.0
"""Degrees the fingers point down for a grasp from the table (gym-aloha's scripted policies too)."""
LOWEST_GRIP = 0.032
"""The lowest grip-site height (m) of a grasp from the table: at `PITCH` the fingertips
reach 2.7 cm below the site, so they stop 4-5 mm above the table. Pressed onto it, the
fingers stick there by friction and cannot close."""


def pitched(arm: str, degrees: float = PITCH) -> np.ndarray:
    """The arm's gripper rotation with its fingers pitched `degrees` down towards the table."""
    return FACING[arm] @ turn((0, 1, 0), degrees)


class AlohaTask(TaskGroup):
    """A gym-aloha task: its MJCF, task class and sampler, named daa objects."""

    xml_file = ""
    """gym-aloha's MJCF of the task (under `gym_aloha/assets`)."""
    gym_id = ""
    """gym-aloha's own gymnasium id of the task (its `AlohaEnv`: the reference daa is checked
    and timed against)."""
    objects: dict[str, str] = {}
    """daa object name -> gym-aloha body name."""
    max_reward = 4
    templates: tuple[str, ...] = ()
    rig = ALOHA_RIG
    robot_type = "aloha"
    varies = False  # gym-aloha's one scene

    def xml_path(self) -> str:
        from gym_aloha.constants import ASSETS_DIR

        return str(ASSETS_DIR / self.xml_file)

    def aloha_task(self):
        raise NotImplementedError

    def object_poses(self, seed: int) -> dict[str, np.ndarray]:
        """gym-aloha's draw for `seed`: object name -> (x, y, z, qw, qx, qy, qz)."""
        raise NotImplementedError

    def make_env(self, config):
        from daa.sim.aloha.env import AlohaDaaEnv

        return AlohaDaaEnv(self, config)

    def sample_seed(self, seed: int) -> EpisodeSpec:
        """The episode of `seed`: gym-aloha's object poses for it, an instruction."""
        poses = {k: (p[:3].copy(), p[3:].copy()) for k, p in self.object_poses(seed).items()}
        instruction = str(np.random.default_rng([seed, 3]).choice(self.templates))
        return EpisodeSpec(task=self.name, instruction=instruction, variation=Variation(), arm=None,
                           objects=dict(self.objects), poses=poses)

    def box_pose(self, spec: EpisodeSpec) -> np.ndarray:
        """The episode's object poses in the order gym-aloha's task reads them (`BOX_POSE`)."""
        return np.concatenate([np.concatenate(spec.poses[name]) for name in self.objects])

    def sample(self, rng, variation) -> EpisodeSpec:
        return self.sample_seed(int(rng.integers(2**31)))

    def success(self, scene) -> bool:
        return scene.reward() == self.max_reward

    def instructions(self) -> set[str]:
        return every_instruction(self.templates)


class TransferCube(AlohaTask):
    name = "aloha-transfer-cube"
    description = "gym-aloha's AlohaTransferCube-v0: the right arm picks the cube and hands it to the left"
    xml_file = "bimanual_viperx_transfer_cube.xml"
    gym_id = "gym_aloha/AlohaTransferCube-v0"
    objects = {"cube": "box"}
    templates = ("transfer the red cube from the right arm to the left arm",
                 "pick up the red cube with the right arm and hand it to the left arm",
                 "hand the red cube over to the left gripper")

    def aloha_task(self):
        from gym_aloha.tasks.sim import TransferCubeTask

        return TransferCubeTask()

    def object_poses(self, seed):
        from gym_aloha.utils import sample_box_pose

        return {"cube": sample_box_pose(seed)}

    def make_expert(self, view, rng):
        return TransferCubeExpert(view, rng)


class Insertion(AlohaTask):
    name = "aloha-insertion"
    description = "gym-aloha's AlohaInsertion-v0: the left arm holds the socket, the right inserts the peg"
    xml_file = "bimanual_viperx_insertion.xml"
    gym_id = "gym_aloha/AlohaInsertion-v0"
    objects = {"peg": "peg", "socket": "socket"}
    templates = ("insert the red peg into the blue socket",
                 "pick up the socket with the left arm and the peg with the right arm and put the peg in",
                 "put the red peg into the blue socket in mid-air")

    def aloha_task(self):
        from gym_aloha.tasks.sim import InsertionTask

        return InsertionTask()

    def object_poses(self, seed):
        from gym_aloha.utils import sample_insertion_pose

        peg, socket = sample_insertion_pose(seed)
        return {"peg": peg, "socket": socket}

    def make_expert(self, view, rng):
        return InsertionExpert(view, rng)


class AlohaExpert(Expert):
    """gym-aloha's table top is the world's z = 0."""

    def table_height(self) -> float:
        return 0.0

    def pose(self, name: str) -> np.ndarray:
        return self.view.scene.body_pose(name)[0]

    def grasp_at(self, arm: str, name: str, offset=(0.0, 0.0, 0.0), R: np.ndarray | None = None):
        """`at(height, opening)` targets of `arm` at object `name`'s position now plus
        `offset` (m, world), `height` above it."""
        rot = pitched(arm) if R is None else R
        jitter = self.jitter(0.001)

        def at(height: float, opening: float):
            def targets():
                p = self.pose(name) + np.asarray(offset) + jitter
                p[2] = max(p[2], LOWEST_GRIP) + height
                return {arm: (p, rot, opening)}
            return targets
        return at


MEET = np.array([0.0, 0.5, 0.22])
"""Where the cube is handed over (gym-aloha's scripted policy meets at 0.25 m)."""


class TransferCubeExpert(AlohaExpert):
    """Right arm: grasp the cube from above at a slant, lift it to the meeting point.
    Left arm: come in level, turned a quarter about its fingers, grasp the cube's left
    half. Then the right lets go and withdraws."""

    def attention_points(self):
        return {"cube": self.pose("cube"), "meet": self.meet}

    def plan(self) -> list[Phase]:
        self.meet = MEET + self.jitter(0.01)
        """Where this episode hands the cube over (the gaze goes there once the cube is lifted)."""
        at_cube = self.grasp_at("right", "cube", (0.008, 0.0, 0.0))
        left_R = FACING["left"] @ turn((1, 0, 0), 90.0)  # fingers close vertically, across the right's
        meet = self.meet

        def to_meet():
            p, R, g = self.command["right"]
            return {"right": (meet + (p - self.pose("cube")), R, g),
                    "left": (meet + (-0.12, 0.0, 0.0), left_R, 1.0)}

        def left_at_cube():
            return {"left": (self.pose("cube") + (-0.01, 0.0, 0.0), left_R, 1.0)}

        def withdraw():
            p, R, _ = self.command["right"]
            return {"right": (p + (0.10, 0.0, 0.04), R, 1.0)}

        return [
            *self.pick_up("right", at_cube, "cube", lift=0.05, steps=(14, 7, 5)),  # looked at till it shuts
            Phase("to meeting point", self.duration(12), "meet", to_meet),
            Phase("reach cube", self.duration(8), "cube", left_at_cube, local=True),
            Phase("settle", 2, "cube", self.stay(), local=True),
            Phase("grasp", self.duration(4, 0.1), "cube", self.stay(("left",), 0.0), local=True),
            Phase("release", 4, "cube", self.stay(("right",), 1.0), local=True),
            Phase("withdraw", self.duration(6), "cube", withdraw),
            Phase("hold", 3, "cube", self.stay()),
        ]


SOCKET_MEET = np.array([-0.06, 0.5, 0.18])
"""Where the left arm holds the socket for the insertion (its centre)."""
PEG_HALF_LENGTH = 0.06
SOCKET_HALF_LENGTH = 0.06
"""Half lengths (m) of gym-aloha's peg and socket along their long (x) axes."""


class InsertionExpert(AlohaExpert):
    """Left arm: grasp the socket's outer end and raise it level. Right arm: grasp the peg's
    outer end, bring it in line with the socket's axis outside its mouth, push it in."""

    def attention_points(self):
        return {"socket": self.pose("socket"), "peg": self.pose("peg"), "mouth": self.socket_mouth()[0]}

    def peg_tip(self) -> tuple[np.ndarray, np.ndarray]:
        """(the peg's inner end, the unit axis pointing to it from the peg's centre): the
        end towards the socket, at world -x."""
        pos, R = self.view.scene.body_pose("peg")
        axis = -R[:, 0] if R[0, 0] > 0 else R[:, 0]
        return pos + PEG_HALF_LENGTH * axis, axis

    def socket_mouth(self) -> tuple[np.ndarray, np.ndarray]:
        """(the centre of the socket's open end towards the peg, its outward unit axis)."""
        pos, R = self.view.scene.body_pose("socket")
        out = R[:, 0] if R[0, 0] > 0 else -R[:, 0]
        return pos + SOCKET_HALF_LENGTH * out, out

    def plan(self) -> list[Phase]:
        # near the centres: a grip off its centre of mass lets a body pivot between the pads
        at_socket = self.grasp_at("left", "socket", (-0.02, 0.0, 0.0))
        at_peg = self.grasp_at("right", "peg", (0.0, 0.0, 0.0))
        socket_goal = SOCKET_MEET + self.jitter(0.008)

        def approach_both():
            return at_socket(0.08, 1.0)() | at_peg(0.08, 1.0)()

        def raise_socket():
            p, R, g = self.command["left"]
            return {"left": (socket_goal + (p - self.pose("socket")), R, g)}

        def peg_to_mouth(gap: float):
            """Targets that put the peg's inner end `gap` (m) outside the socket's mouth
            (inside where negative), the peg turned in line with the socket's axis."""
            def targets():
                p_cmd, R_cmd, g = self.command["right"]
                p, _ = self.view.scene.eef_pose("right")
                tip, axis = self.peg_tip()
                mouth, out = self.socket_mouth()
                turn = geometry.rotation_between(axis, -out)  # the peg then points into the socket
                return {"right": (mouth + gap * out - turn @ (tip - p) + (p_cmd - p), turn @ R_cmd, g)}
            return targets

        return [
            Phase("approach", self.duration(14), "socket", approach_both),
            Phase("pre-grasp socket", self.duration(7), "socket", at_socket(0.0, 1.0), local=True),
            Phase("settle", 2, "socket", self.shift("left"), local=True),
            Phase("grasp socket", self.duration(4, 0.1), "socket", self.shift("left", opening=0.0), local=True),
            Phase("secure", 2, "socket", self.shift("left"), local=True),
            Phase("raise socket", self.duration(10), "peg", raise_socket),
            Phase("pre-grasp peg", self.duration(7), "peg", at_peg(0.0, 1.0), local=True),
            Phase("settle", 2, "peg", self.shift("right"), local=True),
            Phase("grasp peg", self.duration(4, 0.1), "peg", self.shift("right", opening=0.0), local=True),
            Phase("secure", 2, "peg", self.shift("right"), local=True),
            Phase("to socket", self.duration(12), "mouth", peg_to_mouth(0.04)),
            # short phases: each re-aims at the socket as measured (the held peg sags and the
            # socket sways), a closed loop as a person's eye-hand coordination is
            *(Phase("align", 2, "mouth", peg_to_mouth(gap), local=True) for gap in (0.025, 0.015, 0.01)),
            *(Phase("insert", 2, "mouth", peg_to_mouth(gap), local=True) for gap in (0.0, -0.01, -0.02, -0.03)),
            Phase("hold", 3, "mouth", self.stay(), local=True),
        ]
