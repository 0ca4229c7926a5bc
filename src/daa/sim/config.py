"""The simulator's options: one dataclass, every field documented, validated on creation."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from daa.errors import ConfigError
from daa.fovea import SIDE_FRAC
from daa.sim.variations import Variation


@dataclass(frozen=True)
class SimConfig:
    """Options of `daa.sim.make(task, **options)`."""

    object_set: str = "train"
    """`train` objects, or `novel` ones (shapes or colours never in training data)."""
    lighting: str = "easy"
    """Lighting condition: easy, medium or difficult."""
    background: str = "green"
    """Tablecloth: green, yellow, complex or gray (gray is held out of training data)."""
    clutter: str = "none"
    """Distractor objects on the table: none, or some (`daa.sim.clutter`)."""
    table_height: str = "standard"
    """The table top's height: standard, low (3 cm lower) or high (3 cm higher)."""
    height: int = 360
    """Rendered image height per eye (pixels); 16:9 with `width` is the camera's aspect."""
    width: int = 640
    """Rendered image width per eye (pixels), up to 1280."""
    depth: bool = True
    """Whether observations include the left eye's depth (uint16 mm) from the colour pass."""
    shadows: bool = False
    """Render shadows (slower on CPU)."""
    reflections: bool = False
    """Render reflections (slower on CPU)."""
    antialias: bool = True
    """MuJoCo's offscreen 4x multisampling. Off, a software renderer (llvmpipe) draws a
    stereo frame in about half the time (docs/benchmarks.md), but edges come out jagged:
    images differ from those of datasets recorded with it, and a policy trained on one
    should be evaluated on the same."""
    fovea_frac: float = SIDE_FRAC
    """Fovea window side as a fraction of the image width (the paper's 256 of 1280): the
    window of the experts' dual-action labels (`daa.fovea.dual_action_mode`)."""
    max_steps: int = 120
    """Steps (10 Hz) after which an episode is truncated: a cap above every expert's length
    (thread's, the longest, is 78-93); evaluation sets its own horizon from the task."""
    mesh_faces: int = 400
    """Visual meshes are decimated to at most this many triangles each (0 = original meshes)."""
    controller_kp: float = 2500.0
    """Stiffness of the arms' operational-space controller."""
    physics_timestep: float = 0.002
    """MuJoCo timestep (s), robosuite's default. 0.004 would halve the controller cost per
    10 Hz step, but the Robotiq linkage then blows up when it opens on a held object, and
    the t-shirt's fold fails (6 of 20 folded; docs/simulator.md)."""
    torque_every: int = 2
    """Physics substeps per recomputation of the arms' OSC torques (robosuite: 1, i.e.
    500 Hz; 2 = 250 Hz halves the Python controller cost per step)."""
    settle_steps: int = 4
    """Control steps after a reset (not part of the episode) that bring the arms to their
    start poses while the objects come to rest."""

    def __post_init__(self):
        _ = self.variation  # checks the names
        if not (16 <= self.width <= 1280 and 16 <= self.height <= 720):
            raise ConfigError(f"image size {self.height}x{self.width} outside 16x16 .. 720x1280")
        if not 0 < self.fovea_frac <= 1:
            raise ConfigError(f"fovea_frac must be in (0, 1], got {self.fovea_frac}")
        if not self.controller_kp > 0:
            raise ConfigError(f"controller_kp must be positive, got {self.controller_kp}")
        if self.max_steps <= 0:
            raise ConfigError(f"max_steps must be positive, got {self.max_steps}")

    @property
    def variation(self) -> Variation:
        """The variation fields as one `Variation` (the default of every episode)."""
        return Variation.of(self)

    @classmethod
    def from_options(cls, **options) -> SimConfig:
        """Build from keyword options; an unknown option is a ConfigError naming it."""
        valid = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - valid)
        if unknown:
            raise ConfigError(f"unknown simulator option(s) {', '.join(unknown)}; valid: {', '.join(sorted(valid))}")
        return cls(**options)

    def to_dict(self) -> dict:
        return asdict(self)
