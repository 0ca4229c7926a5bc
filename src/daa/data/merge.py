"""`daa dataset merge`: datasets daa wrote joined into one (the shards of `daa generate --ray`,
or datasets generated apart).

Every episode goes through the one writer (`DatasetWriter.copy_episode`): its videos copied
byte for byte, its data table with the episode, frame and task indices renumbered, its
statistics merged as the writer merges them, the new files' SHA-256 recorded in info.json.
The merged dataset is so the one a single writer would have written with the same episodes
in the same order. Commits are batched (`DatasetWriter.batched`): an interrupted merge
leaves whole episodes, and `skip_existing` resumes it.

The sources must agree on what a dataset holds once: the schema (image size, depth and its
storage, image kind, fps), the calibration, the robot, the video encoding and the arm
stiffness. The first difference is one SchemaError naming the source and what differs,
before anything is written.

Each scripted episode once: the expert's episode is a function of its task and seed, so two
sources holding the same (task, seed) hold the same demonstration twice (two runs with one
base seed): refused, naming both. An output that already holds the pair refuses it too,
unless `skip_existing`, which skips it as merged before (the resume of an interrupted merge,
and `generate --ray` merging shards that an earlier merge copied in part). A person's
episodes (`source` human or real) are never duplicates: theirs differ on the same seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

from tqdm import tqdm

from daa.data import layout
from daa.data.episode import task_and_seed
from daa.data.facts import recorded_antialias, recorded_controller_kp
from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.video import VideoCodec
from daa.data.writer import DatasetWriter
from daa.errors import ConfigError, DatasetError, SchemaError

COMMIT_EVERY = 200
"""Episodes copied between two commits of the output (`DatasetWriter.batched`)."""


@dataclass
class MergeSummary:
    """What a merge did."""

    sources: int = 0
    """Datasets read."""
    episodes: int = 0
    """Episodes appended to the output."""
    frames: int = 0
    """Frames appended."""
    skipped: int = 0
    """Episodes the output already held (`skip_existing`)."""


def merge_datasets(
    sources: Sequence[str | Path],
    out: str | Path,
    skip_existing: bool = False,
    order: Callable[[EpisodeMeta], object] | None = None,
    progress: bool = False,
    command: str | None = None,
) -> MergeSummary:
    """Append every episode of `sources` to the dataset `out` (made, or an existing one).

    `order`: a sort key of an episode's metadata (stable: ties keep the sources' order, then
    each source's); None = source after source. `command` goes into the dataset card."""
    from daa.data.card import write_dataset_card

    if not sources:
        raise ConfigError("nothing to merge: name at least one dataset")
    out = Path(out)
    datasets = []
    try:
        for s in sources:
            if Path(s).resolve() == out.resolve():
                raise ConfigError(f"{s} is the output: merge into another folder")
            datasets.append(DaaDataset(s))
        first = datasets[0]
        with DatasetWriter(out, first.schema, first.calibration, first.robot_type or "dual_ur5e",
                           _codec(first)) as writer:
            summary = append_datasets(writer, datasets, skip_existing, order, progress)
    finally:
        for ds in datasets:
            ds.close()
    write_dataset_card(out, command)
    return summary


def append_datasets(
    writer: DatasetWriter,
    sources: Sequence[DaaDataset],
    skip_existing: bool = False,
    order: Callable[[EpisodeMeta], object] | None = None,
    progress: bool = False,
) -> MergeSummary:
    """Append every episode of `sources` through an open `writer` (see `merge_datasets`)."""
    summary = MergeSummary(sources=len(sources))
    if not sources:
        return summary
    reference = DaaDataset(writer.root) if writer.num_episodes else sources[0]
    try:
        for ds in sources:
            _check_alike(ds, reference, writer)
    finally:
        if reference is not sources[0]:
            reference.close()
    existing = {_identity(m) for m in writer.episode_metas()} - {None}
    seen: dict[tuple, tuple[Path, int]] = {}
    plan = []
    for i, ds in enumerate(sources):
        for ep in range(ds.num_episodes):
            meta = ds.episode_meta(ep)
            key = _identity(meta)
            if key is not None and key in seen:
                where, other = seen[key]
                raise DatasetError(ds.root, f"episode {ep} ({key[0]}, seed {key[1]}) is episode "
                                            f"{other} of {where} too: a dataset holds each "
                                            "scripted (task, seed) once (generate with another --seed)")
            if key is not None:
                seen[key] = (ds.root, ep)
            if key is not None and key in existing:
                if not skip_existing:
                    raise DatasetError(ds.root, f"episode {ep} ({key[0]}, seed {key[1]}) is in "
                                                f"{writer.root} already (an interrupted merge? "
                                                "skip what is there with --skip-existing)")
                summary.skipped += 1
                continue
            plan.append((order(meta) if order else 0, i, ep))
    if order is not None:
        plan.sort(key=lambda p: p[0])  # stable: ties keep the sources' order
    with writer.batched(COMMIT_EVERY):
        for _, i, ep in tqdm(plan, desc="merging", unit="ep", disable=not progress):
            writer.copy_episode(sources[i], ep)
            summary.episodes += 1
            summary.frames += sources[i].episode_length(ep)
    return summary


def _identity(meta: EpisodeMeta) -> tuple[str, int] | None:
    """The (task, seed) that makes a scripted episode; None for a person's."""
    return task_and_seed(meta) if meta.source == "sim" else None


def _codec(ds: DaaDataset) -> VideoCodec:
    """The video encoding a dataset records (`daa.codec` of info.json), for the output's."""
    rec = (ds.info.get(layout.DAA_KEY) or {}).get("codec") or {}
    base = VideoCodec()
    return VideoCodec(name=rec.get("name", base.name), gop=rec.get("gop", base.gop), crf=rec.get("crf", base.crf))


def _held_once(ds: DaaDataset) -> dict[str, object]:
    """What a dataset holds once besides its schema, by the name an error gives it."""
    held: dict[str, object] = {"calibration": ds.calibration, "robot_type": ds.robot_type,
                               "codec": (ds.info.get(layout.DAA_KEY) or {}).get("codec")}
    for key in ds.schema.video_keys:
        held[f"{key} video"] = ds.info["features"][key].get("info")
    kps = {recorded_controller_kp(ds.episode_meta(ep)) for ep in range(ds.num_episodes)} - {None}
    held["arm stiffness"] = tuple(sorted(kps))
    held["antialiasing"] = tuple(sorted({recorded_antialias(ds.episode_meta(ep))
                                         for ep in range(ds.num_episodes)} - {None}))
    return held


def _check_alike(ds: DaaDataset, reference: DaaDataset, out: DatasetWriter) -> None:
    """A SchemaError naming `ds` and the first thing it holds otherwise than the output's
    schema, or than `reference` (the output when it has episodes, else the first source)."""
    for f in fields(Schema):
        mine, theirs = getattr(ds.schema, f.name), getattr(out.schema, f.name)
        if mine != theirs:
            raise SchemaError(ds.root, f"{f.name} {mine} differs from {theirs} of {out.root}; "
                                       "a merged dataset holds one")
    mine, theirs = _held_once(ds), _held_once(reference)
    if len(mine["arm stiffness"]) > 1:
        raise SchemaError(ds.root, f"holds episodes of arm stiffness {mine['arm stiffness']}; "
                                   "a merged dataset holds one arm")
    if len(mine["antialiasing"]) > 1:
        raise SchemaError(ds.root, "holds episodes rendered with and without antialiasing; a merged "
                                   "dataset is rendered one way")
    for name, value in mine.items():
        other = theirs[name]
        if name in ("arm stiffness", "antialiasing") and not (value and other):
            continue  # real episodes: no simulated arm or renderer
        if value != other:
            said = "from that" if name == "calibration" else f"{value} from {other}"
            raise SchemaError(ds.root, f"{name} differs {said} of {reference.root}; a merged "
                                       "dataset holds one")
