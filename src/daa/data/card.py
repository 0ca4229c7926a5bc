"""The dataset card: a `README.md` at a dataset's root saying what it holds and how it was made.

Written from the dataset itself (its meta files, never from what a caller believes it
wrote), so a resumed dataset's card counts every episode. The front matter is the Hugging
Face dataset-card header LeRobot writes (`license`, `task_categories: robotics`,
`tags: LeRobot`, `configs` pointing at the parquet files), so a LeRobot user who uploads
the folder gets a card the Hub understands.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

from daa.data import layout
from daa.data.reader import DaaDataset
from daa.data.summary import summarize

CARD_NAME = "README.md"
VARIATIONS = ("object_set", "lighting", "background", "clutter", "table_height")
"""Episode metadata fields that say under which condition an episode was recorded."""


def dataset_card(ds: DaaDataset, command: str | None = None) -> str:
    """The card's Markdown text for `ds`; `command` is the command line that made it."""
    total, rows = summarize(ds)
    s = ds.schema
    instructions: dict[str, set[str]] = defaultdict(set)
    conditions: dict[str, Counter] = {k: Counter() for k in VARIATIONS}
    noise, local_noise, kp, sources = Counter(), Counter(), Counter(), Counter()
    for ep in range(ds.num_episodes):
        meta = ds.episode_meta(ep)
        instructions[meta.task_group].add(ds.episode_task(ep))
        for k in VARIATIONS:
            conditions[k][getattr(meta, k)] += 1
        sources[meta.source] += 1
        noise[meta.extra.get("command_noise_m", 0.0)] += 1
        local_noise[meta.extra.get("command_noise_local_m", 0.0)] += 1
        if "controller_kp" in meta.extra:
            kp[meta.extra["controller_kp"]] += 1
    lines = [
        "---",
        "license: apache-2.0",
        "task_categories:",
        "- robotics",
        "tags:",
        "- LeRobot",
        "- daa",
        "- dual-arm",
        "- gaze",
        "configs:",
        "- config_name: default",
        "  data_files: data/*/*.parquet",
        "---",
        "",
        f"# {ds.root.name}",
        "",
        f"Dual-arm demonstrations with the demonstrator's gaze and a dual-action label per frame "
        f"(0 = global reaching, 1 = local precise interaction), recorded by daa "
        f"({', '.join(f'{n} {src}' for src, n in sorted(sources.items()))} episodes). "
        "The format is LeRobot's v3.0 dataset layout (docs/dataset-format.md of daa).",
        "",
        f"- robot: {ds.robot_type}, {ds.fps} fps",
        f"- episodes: {total.episodes}, frames: {ds.num_frames} ({total.hours * 60:.1f} min)",
        f"- cameras: stereo {s.image_width}x{s.image_height} ({s.image_kind})"
        f"{', left depth (uint16 mm)' if s.depth else ''}",
        f"- distinct instructions: {total.instructions}",
    ]
    if noise.keys() - {0.0}:
        lines.append("- DART-style command noise while reaching (m, episodes): "
                     + ", ".join(f"{k:g}: {n}" for k, n in sorted(noise.items())))
    if local_noise.keys() - {0.0}:
        lines.append("- the same noise in local frames (m, episodes): "
                     + ", ".join(f"{k:g}: {n}" for k, n in sorted(local_noise.items())))
    if kp:
        lines.append("- arm stiffness (kp, episodes): " + ", ".join(f"{k:g}: {n}" for k, n in sorted(kp.items())))
    lines += ["", "## Task groups", "",
              "| task group | episodes | minutes | instructions |", "|---|---|---|---|"]
    lines += [f"| {r.task_group} | {r.episodes} | {r.hours * 60:.1f} | {r.instructions} |" for r in rows]
    lines += ["", "## Conditions", "", "| variation | episodes per value |", "|---|---|"]
    lines += [f"| {k} | {', '.join(f'{v} {n}' for v, n in sorted(c.items()))} |"
              for k, c in conditions.items()]
    lines += ["", "## Features", "", "| key | dtype | shape |", "|---|---|---|"]
    for key, feature in layout.load_info(ds.root).get("features", {}).items():
        lines.append(f"| `{key}` | {feature.get('dtype')} | {tuple(feature.get('shape', ()))} |")
    lines += ["", "## Instructions", ""]
    for group in sorted(instructions):
        lines.append(f"**{group}**")
        lines.append("")
        lines += [f"- {text}" for text in sorted(instructions[group])]
        lines.append("")
    lines += [
        "## Loading",
        "",
        "```python",
        "from daa.data.reader import DaaDataset",
        f'ds = DaaDataset("{ds.root.name}")',
        "frame = ds.frame(0)  # state, action, gaze, dual_action, images",
        "",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        f'ds = LeRobotDataset("local/{ds.root.name}", root="{ds.root.name}")',
        "```",
        "",
        "## How it was made",
        "",
        f"```\n{command}\n```" if command else "Not recorded (written by a library call).",
        "",
    ]
    return "\n".join(lines)


def write_dataset_card(root: str | Path, command: str | None = None) -> Path:
    """Write (atomically, replacing an older one) the card of the dataset at `root`."""
    with DaaDataset(root) as ds:
        text = dataset_card(ds, command)
    path = Path(root) / CARD_NAME
    layout.write_bytes_atomic(path, text.encode())
    return path
