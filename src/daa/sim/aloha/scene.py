"""gym-aloha's bimanual ViperX scene with daa's stereo head camera and grip sites, driven
by 10 Hz end-effector targets.

The model is gym-aloha's own MJCF (its arms, table, objects and actuator gains), with two
cameras and a grip site per gripper added before compiling; the task object is gym-aloha's
(`TransferCubeTask`, `InsertionTask`), so episodes start and succeed as gym-aloha's do.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from daa.sim.aloha.ik import IKConfig, solve
from daa.sim.camera import LEFT_CAMERA, RIGHT_CAMERA, StereoRig, eye_poses

ARM_PREFIX = {"left": "vx300s_left", "right": "vx300s_right"}
"""daa's arm name -> gym-aloha's robot prefix (gym-aloha's left arm stands at world -x)."""
ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
GRIP_SITE = "daa_grip"
GRIP_OFFSET = (0.125, 0.0, 0.0)
"""The grip point in the gripper link's frame: between the finger pads, 3 cm short of the tips."""
ALOHA_RIG = StereoRig(center=(0.0, -0.2, 0.85), lookat=(0.0, 0.48, 0.1), fovy=30.0)
"""The head camera over gym-aloha's table, facing the arms from the operator's side (both
grippers and the whole object area in view at 16:9)."""
CONTROL_SUBSTEPS = 5
"""gym-aloha control steps (50 Hz) per daa step (10 Hz)."""
VISIBLE_GROUPS = (1, 1, 1, 0, 0, 0)
"""gym-aloha's meshes are in geom group 0 (robosuite's collision group): draw groups 0-2."""


def normalize_gripper(finger_qpos: float) -> float:
    """gym-aloha's normalised puppet gripper position: 0 closed, 1 open."""
    from gym_aloha.constants import normalize_puppet_gripper_position

    return float(normalize_puppet_gripper_position(finger_qpos))


@dataclass(frozen=True)
class _Arm:
    qpos: np.ndarray
    """qpos addresses of the six arm joints."""
    dofs: np.ndarray
    """dof addresses of the same joints."""
    site: int
    """The grip site's id."""
    finger_qpos: int
    """qpos address of the left finger joint (the gripper's opening)."""
    fingers: tuple[int, int]
    """Geom ids of the two fingers."""


def build_model(xml_path: str, rig: StereoRig) -> mujoco.MjModel:
    """gym-aloha's MJCF at `xml_path` with the head camera's two eyes and the grip sites."""
    spec = mujoco.MjSpec.from_file(xml_path)
    for name, T in zip((LEFT_CAMERA, RIGHT_CAMERA), eye_poses(rig), strict=True):
        R_mj = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # MuJoCo cameras look along -z, y up
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R_mj.reshape(-1))
        spec.worldbody.add_camera(name=name, pos=T[:3, 3], quat=quat, fovy=rig.fovy)
    for prefix in ARM_PREFIX.values():
        spec.body(f"{prefix}/gripper_link").add_site(name=f"{prefix}/{GRIP_SITE}", pos=GRIP_OFFSET,
                                                     size=[0.005, 0.005, 0.005], rgba=[0, 0, 0, 0])
    return spec.compile()


class AlohaScene:
    """The running simulation of one gym-aloha task: physics, the arms' inverse kinematics
    and the readings an expert may take (`daa.sim.tasks.base.SceneReadings`)."""

    def __init__(self, xml_path: str, task, rig: StereoRig, objects: dict[str, str]):
        from dm_control.mujoco import Physics, wrapper

        self.physics = Physics.from_model(wrapper.MjModel(build_model(xml_path, rig)))
        self.task = task
        """gym-aloha's task object: episode start, joint action mapping and reward."""
        self.objects = objects
        """daa object name -> gym-aloha body name."""
        m = self.mj_model
        self._scratch = mujoco.MjData(m)
        self._ik = IKConfig()
        self._arms = {}
        for arm, prefix in ARM_PREFIX.items():
            joints = [m.joint(f"{prefix}/{j}") for j in ARM_JOINTS]
            fingers = (m.geom(f"{prefix}/10_left_gripper_finger").id, m.geom(f"{prefix}/10_right_gripper_finger").id)
            self._arms[arm] = _Arm(np.array([j.qposadr[0] for j in joints]), np.array([j.dofadr[0] for j in joints]),
                                   m.site(f"{prefix}/{GRIP_SITE}").id, int(m.joint(f"{prefix}/left_finger").qposadr[0]),
                                   fingers)
        self._geoms = {name: {g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(body).id}
                       for name, body in objects.items()}
        """daa object name -> its geom ids (the contact checks run every step)."""
        self._targets: dict[str, np.ndarray] = {}
        self.sent: list[np.ndarray] = []
        """Every 14-D joint action sent to gym-aloha's task this episode (50 Hz): replayed in
        gym-aloha's own `AlohaEnv`, they give the same episode (tests/sim/test_aloha.py)."""

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self.physics.model.ptr

    @property
    def mj_data(self) -> mujoco.MjData:
        return self.physics.data.ptr

    def reset(self, box_pose: np.ndarray) -> None:
        """gym-aloha's episode start, the objects at `box_pose` (gym-aloha's `BOX_POSE`)."""
        from gym_aloha.tasks import sim

        sim.BOX_POSE[0] = box_pose  # gym-aloha's task reads its episode's poses from there
        with self.physics.reset_context():  # as dm_control's `control.Environment.reset`
            self.task.initialize_episode(self.physics)
        self._targets = {arm: self.mj_data.qpos[a.qpos].copy() for arm, a in self._arms.items()}
        self.sent = []

    def step(self, targets: dict[str, tuple[np.ndarray, np.ndarray, float]]) -> tuple[float, int]:
        """One 10 Hz step towards each arm's (grip position, rotation, opening) target: the
        joint targets by inverse kinematics, interpolated over gym-aloha's 50 Hz control
        steps. Returns the largest position error (m) inverse kinematics left and the
        highest reward of the control steps (gym-aloha judges every one)."""
        self._scratch.qpos[:] = self.mj_data.qpos
        start, worst = dict(self._targets), 0.0
        for arm, (pos, R, _) in targets.items():
            a = self._arms[arm]
            self._targets[arm], err = solve(self.mj_model, self._scratch, a.site, a.qpos, a.dofs, pos, R,
                                            self._targets[arm], self._ik)
            worst = max(worst, err)
        grip = {arm: float(np.clip(targets[arm][2], 0.0, 1.0)) for arm in ARM_PREFIX}
        n_sub = int(round(0.02 / self.mj_model.opt.timestep))  # gym-aloha's DT
        best = 0
        for k in range(1, CONTROL_SUBSTEPS + 1):
            s = k / CONTROL_SUBSTEPS
            joints = {arm: start[arm] + s * (self._targets[arm] - start[arm]) for arm in ARM_PREFIX}
            action = np.concatenate([joints["left"], [grip["left"]], joints["right"], [grip["right"]]])
            self.sent.append(action)
            self.task.before_step(action, self.physics)  # as `control.Environment.step`
            self.physics.step(n_sub)
            self.task.after_step(self.physics)
            best = max(best, self.reward())
        return worst, best

    def reward(self) -> int:
        """gym-aloha's staged reward now (4: the task is done)."""
        return int(self.task.get_reward(self.physics))

    # --- readings ------------------------------------------------------------------------

    def eef_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        site = self._arms[arm].site
        return self.mj_data.site_xpos[site].copy(), self.mj_data.site_xmat[site].reshape(3, 3).copy()

    def gripper_opening(self, arm: str) -> float:
        return normalize_gripper(self.mj_data.qpos[self._arms[arm].finger_qpos])

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        body = self.mj_model.body(self.objects[name]).id
        return self.mj_data.xpos[body].copy(), self.mj_data.xmat[body].reshape(3, 3).copy()

    def geom_position(self, geom: str) -> np.ndarray:
        return self.mj_data.geom_xpos[self.mj_model.geom(geom).id].copy()

    def fingertip_height(self, arm: str) -> float:
        return float(min(self.mj_data.geom_xpos[g][2] for g in self._arms[arm].fingers))

    def _touching(self, geoms_a: set[int], geoms_b: set[int]) -> bool:
        d = self.mj_data
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
            if (g1 in geoms_a and g2 in geoms_b) or (g2 in geoms_a and g1 in geoms_b):
                return True
        return False

    def is_grasping(self, arm: str, name: str, pads_only: bool = True) -> bool:
        """Whether the object touches both fingers of the arm's gripper."""
        geoms = self._geoms[name]
        return all(self._touching({f}, geoms) for f in self._arms[arm].fingers)

    def holding(self) -> bool:
        return any(self.is_grasping(arm, name) for arm in ARM_PREFIX for name in self.objects)
