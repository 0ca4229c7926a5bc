"""The data schema: every stored feature's name, shape, dtype and unit, in one place.

A frame holds the stereo global vision, both arms' end-effector state, the absolute
action, the demonstrator's gaze and the dual-action label (see docs/dataset-format.md).
Everything that reads or writes frames takes its keys and layouts from here.

Conventions
- World frame: metres, z up. Camera frames follow OpenCV: x right, y down, z forward.
- Rotation 6D (Zhou et al. 2019): the first two columns of the rotation matrix R,
  column after column: ``[R00, R10, R20, R01, R11, R21]``.
- Arm state (10): ``x, y, z, r0..r5, gripper`` with gripper opening in [0, 1]
  (0 closed, 1 fully open). The 20-D state is the left arm then the right arm.
- Gaze (4): left x, y then right x, y, each in [0, 1] of the image width / height, the
  origin at the top-left corner of the image; NaN where the tracker lost the eye.
- Dual action: 0 = global action (reaching), 1 = local action (precise interaction).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np

from daa.errors import ConfigError, SchemaError, UnknownNameError
from daa.rig import (  # noqa: F401  (part of the schema: the state's layout, the calibration)
    ARM_OFFSET,
    ARM_STATE_DIM,
    ARM_STATE_NAMES,
    ARMS,
    GRIPPER,
    POS,
    ROT6D,
    CameraIntrinsics,
    StereoCalibration,
)

DEFAULT_FPS = 10
STATE_DIM = ARM_STATE_DIM * len(ARMS)  # 20
STATE_NAMES = tuple(f"{arm}.{n}" for arm in ARMS for n in ARM_STATE_NAMES)
GAZE_NAMES = ("left.x", "left.y", "right.x", "right.y")
GAZE_DIM = len(GAZE_NAMES)

# Feature keys. `gaze`, `dual_action` and `depth.left` stay outside `observation.*` on
# purpose: LeRobot takes every `observation.*` key, and every image, as a policy input, and
# no LeRobot policy takes a one-channel millimetre map (ACT's ResNet refuses it).
IMAGE_LEFT = "observation.images.left"
IMAGE_RIGHT = "observation.images.right"
DEPTH_LEFT = "depth.left"
LEGACY_DEPTH_LEFT = "observation.depth.left"
"""Where older datasets keep depth (`Schema.depth_storage` `image` or `legacy-array`)."""
DepthStorage = Literal["array", "image", "legacy-array"]
DEPTH_STORAGES = ("array", "image", "legacy-array")
STATE = "observation.state"
ACTION = "action"
GAZE = "gaze"
DUAL_ACTION = "dual_action"
CAMERA_KEYS = (IMAGE_LEFT, IMAGE_RIGHT)

# LeRobot's bookkeeping columns, present in every data file.
TIMESTAMP = "timestamp"
FRAME_INDEX = "frame_index"
EPISODE_INDEX = "episode_index"
INDEX = "index"
TASK_INDEX = "task_index"
BOOKKEEPING = {
    TIMESTAMP: ("float32", (1,)),
    FRAME_INDEX: ("int64", (1,)),
    EPISODE_INDEX: ("int64", (1,)),
    INDEX: ("int64", (1,)),
    TASK_INDEX: ("int64", (1,)),
}

Kind = Literal["video", "image", "depth", "numeric"]


@dataclass(frozen=True)
class Feature:
    """One stored feature of a frame."""

    key: str
    """Column (or video) name in the LeRobot layout."""
    kind: Kind
    """`video` (lossy mp4), `image` (lossless, inside parquet), `depth` or `numeric`."""
    dtype: str
    """numpy dtype of one frame's value as the reader returns it."""
    shape: tuple[int, ...]
    """Shape of one frame's value (H, W, C for images, H, W for depth)."""
    unit: str
    """Physical unit or value range, for the docs and for `daa dataset info`."""
    names: tuple[str, ...] | None = None
    """Names of the vector entries (numeric features) or of the axes (images)."""
    array: bool = False
    """Depth only: stored as a uint16 (H, W) array per frame (nested fixed-size lists)
    instead of one 16-bit PNG per frame."""

    def lerobot_info(self) -> dict:
        """The entry of this feature in LeRobot's `meta/info.json` `features`."""
        if self.kind == "video":
            return {
                "dtype": "video",
                "shape": list(self.shape),
                "names": ["height", "width", "channels"],
            }
        if self.kind == "image":
            return {
                "dtype": "image",
                "shape": list(self.shape),
                "names": ["height", "width", "channels"],
            }
        if self.kind == "depth" and self.array:
            return {"dtype": self.dtype, "shape": list(self.shape), "names": ["height", "width"],
                    "info": {"depth_unit": "mm"}}
        if self.kind == "depth":  # LeRobot's depth image: a camera of one channel, in mm
            return {
                "dtype": "image",
                "shape": [*self.shape, 1],
                "names": ["height", "width", "channels"],
                "info": {"is_depth_map": True, "depth_unit": "mm"},
            }
        return {"dtype": self.dtype, "shape": list(self.shape), "names": list(self.names or ())}

    def validate(self, value: np.ndarray, where: str = "") -> np.ndarray:
        """Return `value` as this feature's dtype, or raise SchemaError naming the fault."""
        arr = np.asarray(value)
        if arr.shape != self.shape:
            raise SchemaError(
                where or None, f"{self.key}: shape {arr.shape}, expected {self.shape}"
            )
        want = np.dtype(self.dtype)
        if arr.dtype != want:
            if not np.can_cast(arr.dtype, want, casting="same_kind"):
                raise SchemaError(where or None, f"{self.key}: dtype {arr.dtype}, expected {want}")
            arr = arr.astype(want)
        return arr


@dataclass(frozen=True)
class Schema:
    """The features of one dataset: which cameras, at which resolution, with or without depth."""

    image_height: int = 360
    """Height of each global-vision frame in pixels (sim default 360, real 720)."""
    image_width: int = 640
    """Width of each global-vision frame in pixels (sim default 640, real 1280)."""
    depth: bool = False
    """Whether the dataset stores the left depth (uint16 millimetres, key `depth_key`)."""
    depth_storage: DepthStorage = "array"
    """How depth is stored: `array` (`depth.left`, a uint16 (H, W) array per frame outside
    `observation.*`, so LeRobot loads it and `lerobot-train` of any policy leaves it out of
    the inputs; zstd keeps it as small as a 16-bit PNG), or the forms of older datasets,
    under `observation.depth.left`: `image` (LeRobot's depth camera, a 16-bit PNG per frame,
    on which `lerobot-train --policy.type=act` fails: ACT's ResNet takes three channels) and
    `legacy-array` (nested lists, typed by LeRobot as state). Read back bit for bit in all
    three; a resumed dataset keeps its form."""
    image_kind: Literal["video", "image"] = "video"
    """How camera frames are stored: `video` (mp4, lossy) or `image` (PNG in parquet, lossless)."""
    fps: int = DEFAULT_FPS
    """Frames per second of every episode."""

    def __post_init__(self):
        if self.image_height <= 0 or self.image_width <= 0:
            raise ConfigError(
                f"image size must be positive, got {self.image_height}x{self.image_width}"
            )
        if self.image_height % 2 or self.image_width % 2:
            raise ConfigError(
                f"image size must be even for video encoding, got {self.image_height}x{self.image_width}"
            )
        if self.image_kind not in ("video", "image"):
            raise UnknownNameError("image kind", self.image_kind, ["video", "image"])
        if self.depth_storage not in DEPTH_STORAGES:
            raise UnknownNameError("depth storage", self.depth_storage, list(DEPTH_STORAGES))
        if self.fps <= 0:
            raise ConfigError(f"fps must be positive, got {self.fps}")

    @property
    def depth_key(self) -> str:
        """The key of the depth feature in this dataset's frames and files."""
        return DEPTH_LEFT if self.depth_storage == "array" else LEGACY_DEPTH_LEFT

    @property
    def features(self) -> dict[str, Feature]:
        """Every feature of a frame, by key, in storage order."""
        hw3 = (self.image_height, self.image_width, 3)
        feats = [
            Feature(IMAGE_LEFT, self.image_kind, "uint8", hw3, "RGB 0..255"),
            Feature(IMAGE_RIGHT, self.image_kind, "uint8", hw3, "RGB 0..255"),
        ]
        if self.depth:
            feats.append(
                Feature(
                    self.depth_key,
                    "depth",
                    "uint16",
                    hw3[:2],
                    "millimetres along the optical axis, 0 = no depth",
                    array=self.depth_storage != "image",
                )
            )
        feats += [
            Feature(
                STATE,
                "numeric",
                "float32",
                (STATE_DIM,),
                "m, 6D rotation, gripper [0,1]",
                STATE_NAMES,
            ),
            Feature(
                ACTION,
                "numeric",
                "float32",
                (STATE_DIM,),
                "absolute target state for t+1",
                STATE_NAMES,
            ),
            Feature(
                GAZE,
                "numeric",
                "float32",
                (GAZE_DIM,),
                "[0,1] of width/height, NaN = lost",
                GAZE_NAMES,
            ),
            Feature(DUAL_ACTION, "numeric", "int64", (1,), "0 global, 1 local", ("local",)),
        ]
        return {f.key: f for f in feats}

    @property
    def camera_keys(self) -> tuple[str, ...]:
        return CAMERA_KEYS

    @property
    def video_keys(self) -> tuple[str, ...]:
        """The cameras stored as mp4 files (none when stored as images in the data files)."""
        return self.camera_keys if self.image_kind == "video" else ()

    @property
    def numeric_keys(self) -> tuple[str, ...]:
        return tuple(k for k, f in self.features.items() if f.kind == "numeric")

    def validate_frame(
        self, frame: dict[str, np.ndarray], where: str = ""
    ) -> dict[str, np.ndarray]:
        """Check one frame against the schema; return it with values cast to the stored dtypes."""
        feats = self.features
        missing = [k for k in feats if k not in frame]
        if missing:
            raise SchemaError(where or None, f"frame lacks {', '.join(missing)}")
        extra = [k for k in frame if k not in feats]
        if extra:
            raise SchemaError(where or None, f"frame has unknown keys {', '.join(extra)}")
        out = {k: feats[k].validate(frame[k], where) for k in feats}
        dual = int(out[DUAL_ACTION][0])
        if dual not in (0, 1):
            raise SchemaError(where or None, f"{DUAL_ACTION} must be 0 or 1, got {dual}")
        return out

    def to_dict(self) -> dict:
        return asdict(self)


# --- Calibration and metadata ------------------------------------------------------------


LIGHTINGS = ("easy", "medium", "difficult")
NAMED_BACKGROUNDS = ("green", "yellow", "complex", "gray")
"""Tablecloths of fixed colours (`daa.sim.variations.TABLECLOTH`), the background experiment's."""
BACKGROUNDS = (*NAMED_BACKGROUNDS, "random")
"""Every tablecloth; `random` is one drawn per episode from its seed (a training-data
randomisation, `daa.sim.variations.sample_tablecloth`)."""
OBJECT_SETS = ("train", "novel")
CLUTTERS = ("none", "some")
"""Distractor objects on the table: none, or some (`daa.sim.clutter`)."""
TABLE_HEIGHTS = ("standard", "low", "high")
"""The table top's height against the robots and the head camera (`daa.sim.variations.TABLE_HEIGHT`)."""
SOURCES = ("sim", "human", "real")
"""Who drove the arms: the simulator's scripted expert (`sim`), a person teleoperating the
simulator (`human`, `daa teleop`) or a real robot's recording (`real`)."""


@dataclass(frozen=True)
class EpisodeMeta:
    """What an episode is, beside its frames: stored per episode in `meta/episodes`."""

    task_group: str
    """The paper's task group (grasp, place, pick, bottle, move-bowl, thread, ...)."""
    object_set: str = "train"
    """`train` objects or `novel` ones (shapes or colours never in training data)."""
    lighting: str = "easy"
    """Lighting condition: easy, medium or difficult."""
    background: str = "green"
    """Tablecloth: green (default), yellow, complex or gray."""
    clutter: str = "none"
    """Distractor objects: none (default; datasets from before have none) or some."""
    table_height: str = "standard"
    """The table's height: standard (default; datasets from before have it), low or high."""
    success: bool = True
    """Whether the demonstration (or rollout) succeeded."""
    source: str = "sim"
    """`sim`: the simulator's scripted expert; `human`: a person at `daa teleop` in the
    simulator; `real`: a real-robot recording."""
    seed: int | None = None
    """The seed that regenerates this episode in the simulator, if any."""
    extra: dict = field(default_factory=dict)
    """Anything else worth keeping (object names, label provenance, ...); JSON-serialisable."""

    def __post_init__(self):
        for kind, value, valid in (
            ("lighting", self.lighting, LIGHTINGS),
            ("background", self.background, BACKGROUNDS),
            ("object set", self.object_set, OBJECT_SETS),
            ("clutter", self.clutter, CLUTTERS),
            ("table height", self.table_height, TABLE_HEIGHTS),
            ("source", self.source, SOURCES),
        ):
            if value not in valid:
                raise UnknownNameError(kind, value, valid)

    def to_dict(self) -> dict:
        return asdict(self)
