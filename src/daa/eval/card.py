"""Model cards for shipped policy folders: a YAML header (as the Hugging Face Hub reads
it), what the model is and how to run it (`daa.eval.pretrained.model_card`), where it came
from (`provenance.json`) and what it reached (tables pooled from evaluation folders'
`results.json`). `daa card FOLDER --eval LABEL=DIR ...` writes `FOLDER/README.md`."""

from __future__ import annotations

import json
from pathlib import Path

from daa.errors import ConfigError

HEADER = """---
library_name: daa
license: apache-2.0
pipeline_tag: robotics
tags: [robotics, imitation-learning, dual-arm, gaze, foveated-vision, mujoco]
---
"""


def provenance_section(prov: dict, facts=None) -> str:
    """Where a shipped model came from, from its `provenance.json` and what it learned from
    (its `TrainingFacts`; older models kept the image size and stiffness in the provenance)."""
    data = prov.get("data") or {}
    size = list(facts.size) if facts is not None else prov.get("image_size", [])
    kp = facts.controller_kp if facts is not None and facts.controller_kp else data.get("controller_kp", "?")
    machine = prov.get("machine") or {}
    wall = prov.get("wall_time_s") or {}
    rows = [("command", f"`{prov.get('command', '?')}`"), ("commit", f"`{prov.get('commit', '?')}`"),
            ("demonstrations", f"{data.get('episodes_per_task', '?')} per task of "
                               f"{', '.join(data.get('tasks', [])) or '?'} (seed {data.get('seed', '?')}, "
                               f"{data.get('noise_m', '?')} m command noise, arm stiffness {kp})"),
            ("images", "x".join(str(v) for v in reversed(size)) or "?"),
            ("ensemble", f"{1 + len(prov.get('members') or {})} policies trained alike, averaged each step"),
            ("machine", f"{machine.get('cpus', '?')} CPU cores, torch {machine.get('torch', '?')}, "
                        f"GPU {machine.get('cuda') or 'none'}"),
            ("wall time of each stage's work (s)", ", ".join(f"{k} {v}" for k, v in wall.items()) or "?"),
            ("stages found done and resumed", ", ".join(prov.get("resumed") or []) or "none")]
    return "## Provenance\n\n| | |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in rows)


def evaluation_section(evaluations: dict[str, list[Path]]) -> str:
    """One row per label: the episodes of its folders pooled, overall and per task group."""
    from daa.eval.metrics import group_rates, rate_of
    from daa.eval.results import load_results

    pooled = {}
    for label, folders in evaluations.items():
        episodes = []
        for folder in folders:
            results, _meta = load_results(folder)
            agents = sorted({r.agent for r in results} - {"expert"})
            if len(agents) != 1:
                raise ConfigError(f"{folder}: holds agents {agents}; a card pools one agent's episodes")
            episodes += [r for r in results if r.agent == agents[0]]
        pooled[label] = episodes
    groups = list(dict.fromkeys(r.task_group for eps in pooled.values() for r in eps))
    lines = ["## Evaluation", "", "Success in the daa simulator (95% Wilson intervals), every episode "
             "on a held-out seed (2^31 + i, never a training seed):", "",
             "| seeds | overall | " + " | ".join(groups) + " |", "|---|---|" + "---|" * len(groups)]
    for label, eps in pooled.items():
        rates = group_rates(eps, "task_group")
        cells = [f"{rates[g].successes}/{rates[g].trials}" if g in rates else "-" for g in groups]
        lines.append(f"| {label} | {rate_of(eps)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_card(folder: str | Path, evaluations: dict[str, list[Path]] | None = None) -> Path:
    """`folder/README.md` for a shipped run folder (or an export) and its evaluations."""
    from daa.eval.policies import load_policy
    from daa.eval.pretrained import model_card

    folder = Path(folder)
    prov_file = folder / "provenance.json"
    extra = ""
    if prov_file.is_file():
        try:
            from daa.data.facts import run_facts

            extra += "\n" + provenance_section(json.loads(prov_file.read_text()), run_facts(folder))
        except json.JSONDecodeError as e:
            raise ConfigError(f"{prov_file}: not JSON ({e})") from e
    if evaluations:
        extra += "\n" + evaluation_section(evaluations)
    card = folder / "README.md"
    card.write_text(model_card(load_policy(folder), extra))
    return card
