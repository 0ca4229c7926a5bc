"""Scene variations for the robustness tests: lighting, tablecloth, object set, clutter,
table height.

Each variation is a small edit of the scene's MJCF before it is compiled, so a variation
is part of the episode's model and a seed reproduces it. Names come from the schema.
"""

from __future__ import annotations

import colorsys
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from daa.data.schema import BACKGROUNDS, CLUTTERS, LIGHTINGS, OBJECT_SETS, TABLE_HEIGHTS
from daa.errors import UnknownNameError

TRAIN_BACKGROUNDS = ("green", "yellow", "complex")
"""Tablecloths used for training data by default; gray is held out."""


@dataclass(frozen=True)
class Lighting:
    """One lighting condition: a key light plus the renderer's head light."""

    diffuse: tuple[float, float, float]
    """Key light colour and intensity (RGB, 0..1)."""
    direction: tuple[float, float, float]
    """Direction the key light shines (world, need not be normalised)."""
    ambient: tuple[float, float, float]
    """Head light ambient term: how much of the scene is lit without direct light."""
    headlight: tuple[float, float, float]
    """Head light diffuse term (light from the camera)."""


LIGHTING = {
    "easy": Lighting((0.8, 0.8, 0.8), (0.0, 0.2, -1.0), (0.35, 0.35, 0.35), (0.4, 0.4, 0.4)),
    "medium": Lighting((0.75, 0.65, 0.5), (0.6, -0.5, -0.6), (0.2, 0.2, 0.2), (0.25, 0.25, 0.25)),
    "difficult": Lighting((0.5, 0.55, 0.9), (-0.9, 0.7, -0.3), (0.08, 0.08, 0.1), (0.12, 0.12, 0.15)),
}

# Tablecloth textures: MuJoCo builtin textures (no image files). `mark`/`random` add noise.
TABLECLOTH = {
    "green": {"builtin": "flat", "rgb1": "0.22 0.45 0.25", "rgb2": "0.22 0.45 0.25"},
    "yellow": {"builtin": "flat", "rgb1": "0.85 0.75 0.3", "rgb2": "0.85 0.75 0.3"},
    "complex": {"builtin": "checker", "rgb1": "0.7 0.2 0.2", "rgb2": "0.2 0.3 0.7", "mark": "random",
                "random": "0.15", "markrgb": "0.9 0.9 0.9"},
    "gray": {"builtin": "flat", "rgb1": "0.5 0.5 0.5", "rgb2": "0.5 0.5 0.5"},
}


TABLE_HEIGHT = {"standard": 0.0, "low": -0.03, "high": 0.03}
"""Table-top offset (m) of each table height. The robots and the head camera stay: a higher
table brings every object 3 cm nearer the camera and higher in the arms' frame, as
RoboTwin 2.0's table-height axis does."""


@dataclass(frozen=True, order=True)
class Variation:
    """One scene variation, as the simulator builds it, the generator records it and the
    evaluation runs and reports it (`EpisodeSpec.variation`, `EpisodeResult.variation`):
    which objects, which light, which tablecloth. Checked on creation."""

    object_set: str = "train"
    """`train` objects, or `novel` ones (shapes or colours never in training data)."""
    lighting: str = "easy"
    """Lighting condition: easy, medium or difficult."""
    background: str = "green"
    """Tablecloth: green, yellow, complex or gray (gray is held out of training data)."""
    clutter: str = "none"
    """Distractor objects on the table: none, or some (`daa.sim.clutter`)."""
    table_height: str = "standard"
    """The table top's height: standard, low or high (`TABLE_HEIGHT`)."""

    def __post_init__(self):
        check_variation(self.lighting, self.background, self.object_set, self.clutter, self.table_height)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The field names, which are also the simulator options and episode metadata keys."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def of(cls, source) -> Variation:
        """The variation of anything with the same fields (a `SimConfig`, an `EpisodeMeta`)."""
        return cls(**{f.name: getattr(source, f.name) for f in fields(cls)})

    def with_options(self, options: dict[str, str] | None) -> Variation:
        """This variation with some fields replaced by name (`env.reset(options=...)`); an
        unknown name is an UnknownNameError."""
        for key in options or {}:
            if key not in self.keys():
                raise UnknownNameError("reset option", key, self.keys())
        return replace(self, **options) if options else self

    def to_dict(self) -> dict[str, str]:
        return asdict(self)

    def label(self) -> str:
        """`train-easy-green` (`-some` added with clutter, `-high` / `-low` with another
        table height): the variation in a file name."""
        values = [self.object_set, self.lighting, self.background]
        values += [self.clutter] if self.clutter != "none" else []
        values += [self.table_height] if self.table_height != "standard" else []
        return "-".join(values)

    @property
    def table_offset(self) -> float:
        """How far (m) the table top is above its standard height."""
        return TABLE_HEIGHT[self.table_height]


def check_variation(lighting: str, background: str, object_set: str, clutter: str = "none",
                    table_height: str = "standard") -> None:
    """Raise UnknownNameError naming the first unknown variation value."""
    for kind, value, valid in (
        ("lighting", lighting, LIGHTINGS),
        ("background", background, BACKGROUNDS),
        ("object set", object_set, OBJECT_SETS),
        ("clutter", clutter, CLUTTERS),
        ("table height", table_height, TABLE_HEIGHTS),
    ):
        if value not in valid:
            raise UnknownNameError(kind, value, valid)


def _fmt(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:g}" for x in v)


def apply_lighting(root: ET.Element, name: str) -> None:
    """Replace the scene's lights by the named condition's key light and head light."""
    if name not in LIGHTING:
        raise UnknownNameError("lighting", name, LIGHTING)
    light = LIGHTING[name]
    worldbody = root.find("worldbody")
    for old in list(worldbody.findall("light")):
        worldbody.remove(old)
    worldbody.insert(0, ET.Element(
        "light", name="daa_key_light", pos="0 0 3", dir=_fmt(light.direction), directional="true",
        diffuse=_fmt(light.diffuse), specular="0.2 0.2 0.2", castshadow="true",
    ))
    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    head = visual.find("headlight")
    if head is None:
        head = ET.SubElement(visual, "headlight")
    head.set("ambient", _fmt(light.ambient))
    head.set("diffuse", _fmt(light.headlight))
    head.set("specular", "0.1 0.1 0.1")


RANDOM_CLOTH = "random"
"""The background drawn per episode (`sample_tablecloth`)."""

MIN_CLOTH_SATURATION = 0.35
"""Least HSV saturation of a random cloth's colours, so that no draw is the held-out gray
(saturation 0) or near it: a policy trained on random cloths has still never seen gray."""


def sample_tablecloth(rng: np.random.Generator) -> dict[str, str]:
    """A random tablecloth's MuJoCo texture attributes: a flat, checked or graded cloth in
    colours of any hue, saturation at least `MIN_CLOTH_SATURATION`, value 0.3-0.95, a third
    of them with random flecks (as the `complex` cloth has)."""
    def colour() -> str:
        rgb = colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(MIN_CLOTH_SATURATION, 1), rng.uniform(0.3, 0.95))
        return " ".join(f"{c:.3f}" for c in rgb)

    builtin = str(rng.choice(["flat", "checker", "gradient"]))
    first = colour()
    texture = {"builtin": builtin, "rgb1": first, "rgb2": first if builtin == "flat" else colour()}
    if rng.uniform() < 1 / 3:
        texture |= {"mark": "random", "random": f"{rng.uniform(0.05, 0.2):.3f}", "markrgb": colour()}
    return texture


def apply_tablecloth(root: ET.Element, name: str, table_geom: str = "table_visual",
                     texture: dict[str, str] | None = None) -> None:
    """Dress the table top's visual geom in the named tablecloth (`random`: in `texture`,
    the episode's draw from `sample_tablecloth`)."""
    if name == RANDOM_CLOTH:
        if texture is None:
            raise ValueError("a random tablecloth needs its drawn texture (sample_tablecloth)")
    elif name in TABLECLOTH:
        texture = TABLECLOTH[name]
    else:
        raise UnknownNameError("background", name, (*TABLECLOTH, RANDOM_CLOTH))
    asset = root.find("asset")
    ET.SubElement(asset, "texture", name="daa_cloth", type="2d", width="256", height="256", **texture)
    ET.SubElement(asset, "material", name="daa_cloth", texture="daa_cloth", texrepeat="6 6",
                  specular="0.05", shininess="0.0", reflectance="0.0")
    for geom in root.iter("geom"):
        if geom.get("name") == table_geom:
            geom.set("material", "daa_cloth")
            geom.attrib.pop("rgba", None)
            return
    raise ValueError(f"scene has no geom {table_geom!r} to dress")
