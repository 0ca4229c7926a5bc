"""The object catalogue: small graspable objects and the fixtures tasks use, as robosuite models.

Objects are MuJoCo primitives (no mesh files) so any shape compiles fast and renders cheap.
The catalogue is split into a training set and a novel set: the novel set holds shapes
and colours that never appear in training data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from robosuite.models.objects import BallObject, BoxObject, CapsuleObject, CylinderObject

from daa.errors import UnknownNameError

COLOURS = {
    "red": (0.85, 0.1, 0.1),
    "blue": (0.1, 0.25, 0.85),
    "orange": (0.95, 0.5, 0.05),
    "white": (0.92, 0.92, 0.9),
    "black": (0.08, 0.08, 0.08),
    "cyan": (0.1, 0.75, 0.8),
    "purple": (0.5, 0.15, 0.7),  # novel
    "pink": (0.95, 0.45, 0.65),  # novel
}
TRAIN_COLOURS = ("red", "blue", "orange", "white", "black", "cyan")
NOVEL_COLOURS = ("purple", "pink")


def rgba(colour: str) -> tuple[float, ...]:
    """The opaque RGBA of a catalogue colour (a key of COLOURS), as robosuite takes it."""
    return (*COLOURS[colour], 1.0)


# Small objects (1-4 cm). Size ranges are (min, max) per dimension in metres, as robosuite
# primitive sizes: box half-extents, cylinder/capsule (radius, half-length), ball (radius,).
SMALL_SHAPES = {
    "cube": ("box", ((0.009, 0.016),) * 3),
    "nut": ("cylinder", ((0.010, 0.015), (0.008, 0.010))),
    "candy": ("capsule", ((0.011, 0.012), (0.008, 0.012))),
    "peg": ("cylinder", ((0.007, 0.010), (0.014, 0.02))),
    "ball": ("ball", ((0.011, 0.016),)),  # novel
    "bar": ("box", ((0.008, 0.010), (0.018, 0.022), (0.008, 0.010))),  # novel
}
TRAIN_SHAPES = ("cube", "nut", "candy", "peg")
NOVEL_SHAPES = ("ball", "bar")


@dataclass(frozen=True)
class ObjectChoice:
    """One sampled object: what it is and how big."""

    shape: str
    """Catalogue name, e.g. `cube`."""
    colour: str
    """Colour name (a key of COLOURS)."""
    size: tuple[float, ...]
    """Primitive size (see SMALL_SHAPES)."""
    size_word: str
    """`small` or `large`, relative to the middle of the shape's size range."""

    def describe(self, with_size: bool = False) -> str:
        """The noun phrase the instructions use: "red cube", "small red cube"."""
        words = ([self.size_word] if with_size else []) + [self.colour, self.shape]
        return " ".join(words)

    @property
    def half_height(self) -> float:
        """Half the object's height when it rests on the table in its default pose."""
        kind = SMALL_SHAPES[self.shape][0]
        if kind == "box":
            return self.size[2]
        if kind == "cylinder":
            return self.size[1]
        return self.size[0]  # ball and lying capsule: the radius

    @property
    def grasp_width(self) -> float:
        """The width the fingers close across (m)."""
        kind = SMALL_SHAPES[self.shape][0]
        return 2 * (self.size[0] if kind != "box" else min(self.size[0], self.size[1]))

    def to_dict(self) -> dict:
        return {"shape": self.shape, "colour": self.colour, "size": list(self.size), "size_word": self.size_word}


def small_object_phrases() -> list[str]:
    """Every noun phrase `ObjectChoice.describe` gives, of either set, with its size or not."""
    nouns = [f"{c} {s}" for c in COLOURS for s in TRAIN_SHAPES + NOVEL_SHAPES]
    return nouns + [f"{w} {n}" for w in ("small", "large") for n in nouns]


def sample_small_object(rng: np.random.Generator, object_set: str) -> ObjectChoice:
    """A small object from the training set, or from the novel set (novel shape or colour)."""
    if object_set == "train":
        shape, colour = rng.choice(TRAIN_SHAPES), rng.choice(TRAIN_COLOURS)
    elif object_set == "novel":
        if rng.random() < 0.5:
            shape, colour = rng.choice(NOVEL_SHAPES), rng.choice(TRAIN_COLOURS + NOVEL_COLOURS)
        else:
            shape, colour = rng.choice(TRAIN_SHAPES), rng.choice(NOVEL_COLOURS)
    else:
        raise UnknownNameError("object set", object_set, ("train", "novel"))
    ranges = SMALL_SHAPES[str(shape)][1]
    u = rng.random()
    size = tuple(float(lo + u * (hi - lo)) for lo, hi in ranges)
    return ObjectChoice(str(shape), str(colour), size, "large" if u >= 0.5 else "small")


def build_small_object(choice: ObjectChoice, name: str):
    """The robosuite model of a sampled small object (a free body)."""
    kind = SMALL_SHAPES[choice.shape][0]
    common = dict(name=name, rgba=rgba(choice.colour), friction=(1.5, 0.01, 0.001), density=400.0,
                  solref=(0.01, 1.0), solimp=(0.95, 0.99, 0.001))
    if kind == "box":
        return BoxObject(size=choice.size, **common)
    if kind == "cylinder":
        return CylinderObject(size=choice.size, **common)
    if kind == "capsule":
        return CapsuleObject(size=choice.size, **common)
    return BallObject(size=choice.size, **common)
