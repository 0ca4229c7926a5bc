"""The robosuite scene: two UR5e arms side by side at a table, a stereo head camera, a task's objects.

One robosuite environment class serves every task group: the group supplies the objects
and their poses (`TaskGroup.build_objects`, `TaskGroup.initial_poses`) for the episode
`spec` set before each (hard) reset, so every episode compiles its own model and a seed
reproduces it, variations included. Both arms take absolute end-effector poses in the
world frame (OSC_POSE, `input_type: absolute`) at 10 Hz; grippers take an opening target.

Arm naming follows the robots' own point of view (they face +x): robot1 stands at +y and
is the *left* arm, robot0 at -y the *right* arm. The left gripper is black, the right white.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from typing import Any, Protocol

import mujoco
import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.two_arm_env import TwoArmEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask

from daa.sim.camera import StereoRig, camera_elements
from daa.sim.meshes import decimate_visual_meshes
from daa.sim.variations import Variation, apply_lighting, apply_tablecloth


class SceneSpec(Protocol):
    """What the scene reads of an episode's spec (`daa.sim.tasks.base.EpisodeSpec`)."""

    variation: Variation
    extra: dict
    """Draws beside the task's own; the scene reads `tablecloth` (a random cloth's texture)."""


class SceneTask(Protocol):
    """What the scene asks of a task group (`daa.sim.tasks.base.TaskGroup`): its objects,
    their start poses and its success check. A protocol, so the scene (below the tasks)
    never imports them."""

    def build_objects(self, spec: Any) -> dict[str, Any]: ...

    def initial_poses(self, spec: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]: ...

    def edit_model(self, root: ET.Element, spec: Any) -> None: ...

    def control(self, scene: TabletopScene) -> None: ...

    def success(self, scene: TabletopScene) -> bool: ...

TABLE_SIZE = (0.8, 1.0, 0.05)
TABLE_TOP_Z = 0.8
"""Height (world z, m) of the standard table's top; `table_top` gives an episode's."""
ROBOT_FOR_ARM = {"left": 1, "right": 0}
GRIPPER_COLOUR = {"left": (0.08, 0.08, 0.08, 1.0), "right": (0.95, 0.95, 0.95, 1.0)}
GRIPPER_NAME = {"left": "left black gripper", "right": "right white gripper"}
HOME = {"left": (-0.30, 0.36, 1.06), "right": (-0.30, -0.36, 1.06)}
"""Start position (world, m) of each grip site; the gripper points down (R_DOWN)."""
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Grip-site rotation pointing straight down; the fingers close along world y."""
FINGER_CLOSED = 0.8  # Robotiq 85 finger joint angle (rad) when fully closed
FINGERTIP_TABLE_FRICTION = 0.15
"""Sliding friction of fingertips on the table top: low, like hard plastic on a smooth
tablecloth, so fingers pressed onto the table can still close under a thin object."""
PAD_EXTENSION = 0.0035
"""How far (m) each finger pad is lengthened towards the tip: 1.5 mm past the fingertip."""
PAD_THICKENING = 0.001
"""How far (m) each pad's face is moved towards the other finger, so the pad, not the
fingertip 0.3 mm behind it, is what touches a thin object's rim (and never its top)."""
FINGER_BOXES = ("fingertip_collision", "fingerpad_collision")
FINGER_SIDES = ("left", "right")


def controller_config(kp: float = 300.0) -> dict:
    """UR5e OSC_POSE taking absolute world-frame poses (position + axis-angle)."""
    cfg = copy.deepcopy(load_composite_controller_config(controller="BASIC", robot="UR5e"))
    cfg["body_parts"] = {"right": cfg["body_parts"]["right"]}  # a UR5e has one arm, no torso
    arm = cfg["body_parts"]["right"]
    arm.update(input_type="absolute", input_ref_frame="world", kp=kp)
    return cfg


def fine_fingertips(root: ET.Element) -> None:
    """Fit the Robotiq fingers for thin objects, in the compiled scene XML.

    The stock pads stop 2 mm short of the fingertip, so a pad never reaches a coin lying
    on the table: each pad is extended 1.5 mm past the tip, so its edge is what meets the
    table, and stands 1.3 mm proud of the fingertip. Finger-table contacts get their own
    low friction (explicit pairs; the finger bodies' automatic contacts with the table
    are excluded), so fingertips resting on the table slide closed.
    """
    contact = root.find("contact")
    if contact is None:
        contact = ET.SubElement(root, "contact")
    prefixes = [f"gripper{robot}_right_{side}_" for robot in ROBOT_FOR_ARM.values() for side in FINGER_SIDES]
    pads = {f"{prefix}fingerpad_collision" for prefix in prefixes}
    for geom in root.iter("geom"):
        if geom.get("name") in pads:
            size = [float(v) for v in geom.get("size").split()]
            pos = [float(v) for v in geom.get("pos").split()]
            size[1] += PAD_THICKENING / 2  # thicker towards the other finger (local -y)
            pos[1] -= PAD_THICKENING / 2
            size[2] += PAD_EXTENSION / 2
            pos[2] += PAD_EXTENSION / 2
            geom.set("size", " ".join(f"{v:.6f}" for v in size))
            geom.set("pos", " ".join(f"{v:.6f}" for v in pos))
    for prefix in prefixes:
        ET.SubElement(contact, "exclude", body1=f"{prefix}inner_finger", body2="table")
        for geom in ("inner_finger_collision", *FINGER_BOXES):
            ET.SubElement(contact, "pair", geom1=f"{prefix}{geom}", geom2="table_collision", condim="3",
                          friction=f"{FINGERTIP_TABLE_FRICTION} {FINGERTIP_TABLE_FRICTION} 0.005 0.0001 0.0001")


def table_top(variation: Variation) -> float:
    """Height (world z, m) of the table top in a scene of `variation` (its table height)."""
    return TABLE_TOP_Z + variation.table_offset


class TabletopScene(TwoArmEnv):
    """robosuite environment for every daa task group (see the module docstring)."""

    def __init__(self, task: SceneTask, spec: SceneSpec, rig: StereoRig, mesh_faces: int, kp: float = 300.0,
                 timestep: float = 0.002, stock_cameras: dict | None = None, torque_every: int = 1):
        """`stock_cameras` (for `daa bench sim` only): robosuite's own camera observables,
        e.g. {"camera_heights": 360, ...}, instead of daa's renderer."""
        self.task, self.spec, self.rig, self.mesh_faces = task, spec, rig, mesh_faces
        self.physics_timestep = timestep
        self.torque_every, self._substep = max(1, int(torque_every)), 0
        self.stock = stock_cameras is not None
        self.objects: dict[str, Any] = {}
        self._arms_built = False
        cameras = dict(use_camera_obs=True, has_offscreen_renderer=True, **stock_cameras) if self.stock else dict(
            use_camera_obs=False, has_offscreen_renderer=False)
        super().__init__(
            robots=["UR5e", "UR5e"],
            env_configuration="parallel",
            controller_configs=controller_config(kp),
            initialization_noise=None,
            has_renderer=False,
            control_freq=10,
            horizon=10_000,
            ignore_done=True,
            hard_reset=True,
            renderer="mujoco",
            **cameras,
        )

    # --- model -----------------------------------------------------------------------------

    def _load_robots(self):
        # Every hard reset (one per episode: the objects change) robosuite would build both
        # arms anew and compile each alone into a model nothing reads, 0.14 s an arm; the
        # arms are the same in every episode, so they are built once.
        if not self._arms_built:
            super()._load_robots()
            self._arms_built = True

    def _destroy_sim(self):
        # robosuite's MjSim.free runs a full gc.collect() at every hard reset (0.1 s, 0.45 s
        # in a process holding torch models); dropping the reference frees it as well.
        self.sim = None

    def _load_model(self):
        super()._load_model()
        for robot, offset in zip(self.robots, (-0.25, 0.25), strict=True):
            xpos = np.array(robot.robot_model.base_xpos_offset["table"](TABLE_SIZE[0])) + (0, offset, 0)
            robot.robot_model.set_base_xpos(xpos)
        arena = TableArena(table_full_size=TABLE_SIZE, table_friction=(1.0, 5e-3, 1e-4),
                           table_offset=(0, 0, self.table_top), has_legs=True)
        arena.set_origin([0, 0, 0])
        for cam in camera_elements(self.rig):
            arena.worldbody.append(cam)
        self.objects = self.task.build_objects(self.spec)
        for name, (pos, quat) in self.task.initial_poses(self.spec).items():
            if not self.objects[name].joints:  # a fixture: placed in the model itself
                body = self.objects[name].get_obj()
                body.set("pos", " ".join(f"{v:.6f}" for v in pos))
                body.set("quat", " ".join(f"{v:.6f}" for v in quat))
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=list(self.objects.values()),
        )

    def _initialize_sim(self, xml_string=None):
        xml = xml_string or self.model.get_xml()
        root = ET.fromstring(decimate_visual_meshes(xml, self.mesh_faces))
        apply_lighting(root, self.spec.variation.lighting)
        apply_tablecloth(root, self.spec.variation.background, texture=self.spec.extra.get("tablecloth"))
        fine_fingertips(root)
        self.task.edit_model(root, self.spec)  # parts robosuite does not model (a flex cloth)
        root.find("option").set("timestep", f"{self.physics_timestep}")
        super()._initialize_sim(ET.tostring(root, encoding="unicode"))
        self._colour_grippers()

    def initialize_time(self, control_freq):
        super().initialize_time(control_freq)
        self.model_timestep = self.physics_timestep  # robosuite reads its macro; we set the XML too

    def _colour_grippers(self):
        """Tell the grippers apart by colour: left black, right white (visual geoms only)."""
        m = self.sim.model._model
        for arm, robot in ROBOT_FOR_ARM.items():
            prefix = f"gripper{robot}_"
            for g in range(m.ngeom):
                if m.geom(g).name.startswith(prefix) and m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                    m.geom_matid[g] = -1
                    m.geom_rgba[g] = GRIPPER_COLOUR[arm]

    def _setup_references(self):
        super()._setup_references()
        m = self.sim.model._model
        self._site = {arm: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"gripper{r}_right_grip_site")
                      for arm, r in ROBOT_FOR_ARM.items()}
        self._finger_qpos = {arm: m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT,
                                                                  f"gripper{r}_right_finger_joint")]
                             for arm, r in ROBOT_FOR_ARM.items()}
        self._finger_ctrl = {arm: [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"gripper{r}_right_finger_{i}")
                                   for i in (1, 2)] for arm, r in ROBOT_FOR_ARM.items()}
        self._gripper_target = {"left": 1.0, "right": 1.0}

    def _reset_internal(self):
        super()._reset_internal()
        for name, (pos, quat) in self.task.initial_poses(self.spec).items():
            obj = self.objects[name]
            if obj.joints:
                self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([pos, quat]))
        self._gripper_target = {"left": 1.0, "right": 1.0}

    def _setup_observables(self):
        if self.stock:
            return super()._setup_observables()
        return {}  # daa reads the state itself; robosuite's per-substep observables cost time

    def reward(self, action=None):
        return float(self._check_success())

    def _check_success(self):
        return bool(self.task.success(self))

    # --- control ---------------------------------------------------------------------------

    def set_gripper_targets(self, left: float, right: float) -> None:
        """Gripper opening targets in [0, 1] (1 open); applied on every physics substep."""
        self._gripper_target = {"left": float(np.clip(left, 0, 1)), "right": float(np.clip(right, 0, 1))}

    def _pre_action(self, action, policy_step=False):
        # robosuite recomputes the OSC torques in Python at every physics substep; holding
        # them for `torque_every` substeps keeps the 2 ms physics and cuts that cost.
        self._substep = 0 if policy_step else self._substep + 1
        if policy_step:
            self.task.control(self)  # once per control step, before its physics
        if self._substep % self.torque_every == 0:
            super()._pre_action(action, policy_step)
        ctrl = self.sim.data._data.ctrl
        for arm, ids in self._finger_ctrl.items():
            ctrl[ids] = FINGER_CLOSED * (1.0 - self._gripper_target[arm])

    # --- state -----------------------------------------------------------------------------

    @property
    def table_top(self) -> float:
        """Height (world z, m) of this episode's table top."""
        return table_top(self.spec.variation)

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self.sim.model._model

    @property
    def mj_data(self) -> mujoco.MjData:
        return self.sim.data._data

    def eef_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of an arm's grip site in the world."""
        d = self.mj_data
        return d.site_xpos[self._site[arm]].copy(), d.site_xmat[self._site[arm]].reshape(3, 3).copy()

    def site_position(self, name: str, site: str) -> np.ndarray:
        """World position of the task object `name`'s important site `site` (e.g. `handle0`)."""
        sid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE,
                                self.objects[name].important_sites[site])
        return self.mj_data.site_xpos[sid].copy()

    def joint_anchor(self, joint: str) -> np.ndarray:
        """World position of the anchor of the MuJoCo joint named `joint`."""
        jid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        return self.mj_data.xanchor[jid].copy()

    def geom_position(self, geom: str) -> np.ndarray:
        """World position of the MuJoCo geom named `geom` (a part of a task object)."""
        gid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        return self.mj_data.geom_xpos[gid].copy()

    def joint_position(self, joint: str) -> float:
        """Position (m or rad) of the one-degree-of-freedom MuJoCo joint named `joint`."""
        jid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        return float(self.mj_data.qpos[self.mj_model.jnt_qposadr[jid]])

    def flex_vertices(self, flex: str) -> np.ndarray:
        """World positions (n, 3) of the vertices of the MuJoCo flex named `flex` (a cloth)."""
        m = self.mj_model
        fid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, flex)
        start = m.flex_vertadr[fid]
        return self.mj_data.flexvert_xpos[start : start + m.flex_vertnum[fid]].copy()

    def is_pinching(self, arm: str, flex: str) -> bool:
        """Whether the flex touches both fingers of the arm's gripper (a pinched cloth)."""
        m, d = self.mj_model, self.mj_data
        fid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, flex)
        gripper = self.robots[ROBOT_FOR_ARM[arm]].gripper["right"]
        fingers = [{mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in gripper.important_geoms[k]}
                   for k in ("left_finger", "right_finger")]
        touched = [False, False]
        for c in d.contact[: d.ncon]:
            if fid in c.flex:
                geom = c.geom[0] if c.geom[0] >= 0 else c.geom[1]
                for i, ids in enumerate(fingers):
                    touched[i] |= geom in ids
        return all(touched)

    def gripper_opening(self, arm: str) -> float:
        """Measured opening in [0, 1] (1 fully open) from the finger joint angle."""
        q = self.mj_data.qpos[self._finger_qpos[arm]]
        return float(np.clip(1.0 - q / FINGER_CLOSED, 0.0, 1.0))

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of a task object's root body."""
        obj = self.objects[name]
        bid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, obj.root_body)
        d = self.mj_data
        return d.xpos[bid].copy(), d.xmat[bid].reshape(3, 3).copy()

    def fingertip_height(self, arm: str) -> float:
        """Height (m, world z) of the lowest point of the arm's pinch edges: the lower edges
        of the finger pads' inner faces, which must get under a thin object's rim."""
        m, d = self.mj_model, self.mj_data
        prefix = f"gripper{ROBOT_FOR_ARM[arm]}_right_"
        lowest = np.inf
        for side in FINGER_SIDES:
            g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{prefix}{side}_fingerpad_collision")
            R, (sx, sy, sz) = d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
            face = d.geom_xpos[g][2] - sy * R[2, 1]  # the inner face is the pad's local -y side
            lowest = min(lowest, face - abs(R[2, 0]) * sx - abs(R[2, 2]) * sz)
        return float(lowest)

    def holding(self) -> bool:
        """Whether either gripper holds any object (or flex) of the scene between both
        fingers (the grasp stage of an evaluation's failure analysis)."""
        flexes = [mujoco.mj_id2name(self.mj_model, mujoco.mjtObj.mjOBJ_FLEX, i) for i in range(self.mj_model.nflex)]
        return any(self.is_grasping(arm, name, pads_only=False) for arm in ROBOT_FOR_ARM for name in self.objects) \
            or any(self.is_pinching(arm, flex) for arm in ROBOT_FOR_ARM for flex in flexes)

    def is_grasping(self, arm: str, name: str, pads_only: bool = True) -> bool:
        """Whether the object touches both fingers of the arm's gripper: both finger pads,
        or with `pads_only=False` any part of each finger (a coin squeezed up between the
        converging fingertips is held there, off the pads)."""
        gripper = self.robots[ROBOT_FOR_ARM[arm]].gripper["right"]
        groups = ("left_fingerpad", "right_fingerpad") if pads_only else ("left_finger", "right_finger")
        geoms = [g.get("name") for g in self.objects[name].get_obj().iter("geom")
                 if g.get("group") == "0" and g.get("contype") != "0"]  # tasks may add geoms to a body
        return bool(self._check_grasp(gripper=[gripper.important_geoms[k] for k in groups], object_geoms=geoms))
