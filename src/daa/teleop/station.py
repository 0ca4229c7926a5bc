"""The teleoperation station: one person, the simulator and the dataset, episode by episode.

The station knows nothing of the web: the server calls it from one thread (the one that
owns the simulator's OpenGL context), and tests drive it directly. An episode goes

    ready ──start──► recording ◄──pause──► paused
      ▲                 │ success test passes: kept as a success, next episode
      │                 │ end (or horizon, or the assisting expert is done)
      │                 ▼
      └──keep/discard── review          (discard or reset work in any phase)

Each control step records the observation, the absolute target sent (`action`), the
stereo gaze and the dual-action label from `daa.fovea.dual_action_mode`, the function
that labels scripted data; a kept episode goes through the one crash-safe
`DatasetWriter`, so a killed station loses at most the episode in progress. Every
episode starts on a new seed and variation, drawn as `daa generate` draws them, so
`daa eval --oracle` regenerates its scene and replays its targets.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from daa.data.schema import ACTION, DUAL_ACTION, GAZE, IMAGE_LEFT, IMAGE_RIGHT, STATE
from daa.errors import ConfigError, UnknownNameError
from daa.fovea import dual_action_mode
from daa.teleop.gaze import GazeSource, PageGaze, stereo_gaze
from daa.teleop.inputs import (
    OperatorInput,
    TeleopSpeeds,
    action_from_pose,
    integrate,
    pose_from_state,
    toggled,
)

ASSISTS = ("none", "expert", "gaze")
"""`none`: the person drives the arms and gazes; `expert`: the scripted expert drives the
arms while the person only gazes; `gaze`: the person drives, the expert's gaze is recorded."""

PHASES = ("ready", "recording", "paused", "review")

EXPERT = "scripted expert"
"""What the metadata names as input device or gaze source when the expert stands in."""


@dataclass
class TeleopConfig:
    """What a teleoperation session records."""

    tasks: tuple[str, ...] = ("grasp",)
    """Task groups (`daa.sim.TASKS`); each new episode takes the group with the fewest
    episodes in the dataset (the earliest listed on a tie)."""
    variations: list[str] | dict | None = None
    """Allowed variations as for `daa generate --variations` (None: its defaults)."""
    seed: int = 0
    """Base seed: episode seeds are `daa.sim.generate.candidate_seed(seed, task, k)`,
    skipping those the dataset holds and those this session used."""
    height: int | None = None
    """Image height of a new dataset (None: 180; a resumed dataset keeps its own)."""
    width: int | None = None
    """Image width of a new dataset (None: 320)."""
    depth: bool | None = None
    """Store the left depth (None: yes, or as the resumed dataset)."""
    controller_kp: float | None = None
    """Arm stiffness (None: the resumed dataset's, else the simulator's)."""
    max_steps: int = 900
    """Control steps (10 Hz) after which a recording ends for review (90 s)."""
    assist: str = "none"
    """One of `ASSISTS`."""
    speeds: TeleopSpeeds = field(default_factory=TeleopSpeeds)
    """How fast the operator's input moves the targets."""

    def __post_init__(self):
        from daa.sim import TASKS

        self.tasks = tuple(self.tasks)
        if not self.tasks:
            raise ConfigError("teleop needs at least one task group")
        for t in self.tasks:
            if t not in TASKS:
                raise UnknownNameError("task", t, TASKS)
        if self.assist not in ASSISTS:
            raise UnknownNameError("assist mode", self.assist, ASSISTS)
        if self.max_steps < 1:
            raise ConfigError(f"teleop max_steps must be >= 1, got {self.max_steps}")


@dataclass
class Tally:
    """This session's counts, shown on the page."""

    kept: int = 0
    successes: int = 0
    discarded: int = 0


class TeleopStation:
    """Owns the simulator, the dataset writer and the episode being recorded."""

    def __init__(self, out: str | Path, config: TeleopConfig, gaze: GazeSource | None = None,
                 command: str | None = None):
        from daa.data.writer import DatasetWriter
        from daa.sim.camera import calibration
        from daa.sim.generate import dataset_kp, dataset_robot, dataset_schema, parse_variations

        self.out, self.config, self.command_line = Path(out), config, command
        self.allowed = parse_variations(config.variations)
        fresh = not (self.out / "meta" / "info.json").is_file()
        self.schema = dataset_schema(self.out, config.height or (180 if fresh else None),
                                     config.width or (320 if fresh else None), config.depth, None)
        rig, robot = dataset_robot(list(config.tasks))  # gym-aloha's tasks have their own camera
        self.calibration = calibration(rig, self.schema.image_width, self.schema.image_height)
        self.writer = DatasetWriter(self.out, self.schema, self.calibration, robot_type=robot)
        try:
            self.kp = dataset_kp(self.writer.episode_metas(), config.controller_kp, self.out)
        except BaseException:
            self.writer.close()
            raise
        self.gaze = gaze or PageGaze()
        self.tally = Tally()
        self._envs: dict = {}
        self._used: dict[str, set[int]] = {t: set() for t in config.tasks}
        self._cursor = dict.fromkeys(config.tasks, 0)
        for meta in self.writer.episode_metas():
            name = (meta.extra or {}).get("task", meta.task_group)
            if name in self._used and meta.seed is not None:
                self._used[name].add(int(meta.seed))
        self.phase = "ready"
        self.message = ""
        self.last_step_s = 0.0
        self.on_preview = None
        """Optional `on_preview(status, left_image)`, called mid-step as soon as the step's
        left image is rendered (the page shows it before the right eye is rendered)."""
        self._stepping = False
        self.next_episode()

    # --- episodes ---------------------------------------------------------------------------

    def _env(self, task: str):
        if task not in self._envs:
            from daa.sim import make

            env = make(task, height=self.schema.image_height, width=self.schema.image_width,
                       depth=self.schema.depth, controller_kp=self.kp, max_steps=10**6)
            env.unwrapped.on_left_image = self._left_rendered
            self._envs[task] = env
        return self._envs[task]

    def _left_rendered(self, left: np.ndarray) -> None:
        if self._stepping and self.on_preview is not None:  # the step being taken counts
            self.on_preview({**self.status(), "step": self.steps + 1}, left)

    def _next_task(self) -> str:
        counts = dict.fromkeys(self.config.tasks, 0)
        for meta in self.writer.episode_metas():
            if meta.task_group in counts:
                counts[meta.task_group] += 1
        return min(self.config.tasks, key=lambda t: (counts[t], self.config.tasks.index(t)))

    def next_episode(self) -> None:
        """Load a new seed and variation of the next task group, ready to start."""
        from daa.sim.generate import candidate_seed, episode_variation, task_variations

        task = self._next_task()
        while True:
            seed = candidate_seed(self.config.seed, task, self._cursor[task])
            self._cursor[task] += 1
            if seed not in self._used[task]:
                break
        self._used[task].add(seed)
        self.task, self.seed = task, seed
        self.variation = episode_variation(task_variations(task, self.allowed), seed)
        self.reset()

    def reset(self) -> None:
        """Back to the start of this episode's seed: what was recorded of it is dropped."""
        from daa.sim.experts import make_expert

        self.env = self._env(self.task)
        self.obs, _ = self.env.reset(seed=self.seed, options=self.variation)
        self.command = pose_from_state(self.obs[STATE])
        self.goals = {arm: pose[2] for arm, pose in self.command.items()}
        self.expert = (make_expert(self.env, np.random.default_rng([self.seed, 7]))
                       if self.config.assist != "none" else None)
        self.rows: dict[str, list] = {}
        self.devices: set[str] = set()
        self.success = False
        self.gaze_now = np.full(4, np.nan, np.float32)
        self.mode = 0
        self.input_seq = 0
        self.phase = "ready"

    @property
    def steps(self) -> int:
        return len(self.rows.get(ACTION, ()))

    def start(self) -> None:
        if self.phase in ("ready", "paused"):
            self.phase, self.message = "recording", ""

    def pause(self) -> None:
        """Stop the simulation (recording) or let it go on (paused)."""
        if self.phase == "recording":
            self.phase = "paused"
        elif self.phase == "paused":
            self.phase = "recording"

    def end(self) -> None:
        """Stop recording; the operator then keeps or discards what was recorded."""
        if self.phase in ("recording", "paused"):
            self.phase = "review"

    def keep(self) -> int | None:
        """Write the episode under review (or being recorded) to the dataset; its index."""
        if self.phase == "ready" or not self.steps:
            return None
        ep = self._write()
        self.next_episode()
        return ep

    def discard(self) -> None:
        """Drop this episode and move to a new seed."""
        if self.steps:
            self.tally.discarded += 1
        self.message = f"discarded {self.task} seed {self.seed}"
        self.next_episode()

    def _write(self) -> int:
        meta = self.env.unwrapped.episode_meta()
        assist = self.config.assist
        extra = {**meta.extra,
                 "input_device": EXPERT if assist == "expert" else ",".join(sorted(self.devices)) or "none",
                 "gaze_source": EXPERT if assist == "gaze" else self.gaze.name,
                 "assist": assist,
                 "recorder": "daa teleop"}
        meta = dataclasses.replace(meta, source="human", success=self.success, extra=extra)
        frames = {k: np.stack(v) for k, v in self.rows.items()}
        ep = self.writer.write_episode(frames, self.env.unwrapped.instruction, meta)
        self.tally.kept += 1
        self.tally.successes += int(self.success)
        outcome = "success" if self.success else "ended by the operator"
        self.message = f"kept episode {ep} ({self.task}, {outcome}, {self.steps} steps)"
        return ep

    # --- one control step -------------------------------------------------------------------

    def step(self, operator: OperatorInput) -> bool:
        """One 10 Hz control step while recording (else nothing); True when it stepped."""
        if self.phase != "recording":
            return False
        t0 = time.perf_counter()
        obs, u = self.obs, self.env.unwrapped
        expert_gaze = None
        if self.expert is not None:
            expert_action, expert_gaze, _ = self.expert.act(obs)
        if self.config.assist == "expert":
            action = np.asarray(expert_action, np.float32)
        else:
            self.devices.add(operator.device)
            self.goals = toggled(self.goals, operator.toggle)
            self.command = integrate(self.command, self.goals, operator, 1.0 / self.schema.fps,
                                     self.config.speeds)
            action = action_from_pose(self.command)
        if self.config.assist == "gaze":
            gaze = np.asarray(expert_gaze, np.float32)
        else:
            left = self.gaze.left_gaze()
            depth = u.depth_at(left) if np.all(np.isfinite(left)) else np.nan
            gaze = stereo_gaze(left, float(depth), u.calibration)
        label = dual_action_mode(obs[STATE], gaze[:2], u.calibration, u.config.fovea_frac)
        self.gaze_now, self.mode, self.input_seq = gaze, int(label), operator.seq
        self._stepping = True
        try:
            next_obs, _, success, _, _ = self.env.step(action)
        finally:
            self._stepping = False
        # recorded only once executed: a refused target leaves the recording as it was
        for k, v in obs.items():
            self.rows.setdefault(k, []).append(v)
        self.rows.setdefault(ACTION, []).append(action)
        self.rows.setdefault(GAZE, []).append(gaze)
        self.rows.setdefault(DUAL_ACTION, []).append(np.array([label], np.int64))
        self.obs = next_obs
        self.last_step_s = time.perf_counter() - t0
        if success:
            self.success = True
            self._write()
            self.next_episode()
        elif self.steps >= self.config.max_steps or (self.expert is not None and self.config.assist == "expert"
                                                     and self.expert.done):
            self.phase = "review"
            self.message = "the horizon is reached" if self.steps >= self.config.max_steps else \
                "the expert's plan is done without success"
        return True

    # --- what the page shows ----------------------------------------------------------------

    def images(self, both: bool = False) -> np.ndarray:
        """The current left image, or left and right side by side."""
        if both:
            return np.concatenate([self.obs[IMAGE_LEFT], self.obs[IMAGE_RIGHT]], axis=1)
        return self.obs[IMAGE_LEFT]

    def status(self) -> dict:
        """The episode's state for the page (JSON)."""
        return {
            "phase": self.phase, "task": self.task, "seed": self.seed,
            "instruction": self.env.unwrapped.instruction, "variation": self.variation,
            "step": self.steps, "max_steps": self.config.max_steps,
            "mode": "local" if self.mode else "global",
            "gaze": [None if not np.isfinite(v) else round(float(v), 4) for v in self.gaze_now],
            "episodes": self.writer.num_episodes, "kept": self.tally.kept, "successes": self.tally.successes,
            "discarded": self.tally.discarded, "assist": self.config.assist,
            "gaze_source": EXPERT if self.config.assist == "gaze" else self.gaze.name,
            "message": self.message, "step_ms": round(self.last_step_s * 1000, 1),
            "input_seq": self.input_seq, "fovea": self.env.unwrapped.config.fovea_frac,
            "size": [self.schema.image_width, self.schema.image_height],
        }

    def close(self) -> None:
        from daa.data.card import write_dataset_card

        for env in self._envs.values():
            env.close()
        self._envs.clear()
        count = self.writer.num_episodes
        self.writer.close()
        if count:
            write_dataset_card(self.out, self.command_line)
