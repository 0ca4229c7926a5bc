"""Render an evaluation's results as a Markdown page with tables, bar charts and videos.

Rendering is separate from evaluating: `render_report(dir)` reads only `results.json`
(and the videos beside it), so a report can be redrawn, or drawn from results made
elsewhere, without running anything. The charts follow the paper's figures: success
rate per task group, per lighting level and per tablecloth, one bar per agent, with
95% Wilson intervals as error bars.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from daa.eval.metrics import (
    EpisodeResult,
    Paired,
    Rate,
    agents_of,
    group_rates,
    paired,
    rate_of,
    value_of,
)
from daa.eval.results import load_results
from daa.eval.stages import StageSettings, failure_stages, stage_table

REPORT_FILE = "report.md"
FIGURES_DIR = "figures"
VARIATION_ORDER = {
    "object_set": ("train", "novel"),
    "lighting": ("easy", "medium", "difficult"),
    "background": ("green", "yellow", "complex", "gray"),
    "clutter": ("none", "some"),
    "table_height": ("low", "standard", "high"),
}
TITLES = {
    "task_group": "Success per task group",
    "object_set": "Seen (train) versus novel objects",
    "lighting": "Robustness to lighting",
    "background": "Robustness to the tablecloth",
    "clutter": "Robustness to distractor objects",
    "table_height": "Robustness to the table's height",
}
EXPERIMENT_KEY = {"objects": "object_set", "lighting": "lighting", "background": "background", "clutter": "clutter",
                  "table": "table_height"}


def _ordered(keys: Sequence[str], order: Sequence[str] = ()) -> list[str]:
    return [k for k in order if k in keys] + [k for k in keys if k not in order]


def _categories(results: Sequence[EpisodeResult], key: str) -> list[str]:
    """The values of `key` the results hold, in the variation's order (its training
    condition first)."""
    return _ordered(list(dict.fromkeys(value_of(r, key) for r in results)), VARIATION_ORDER.get(key, ()))


def bar_chart(
    rates: dict[str, dict[str, Rate]], categories: list[str], title: str, path: Path
) -> Path:
    """Grouped bars: one group per category, one bar per agent, Wilson 95% error bars.

    `rates[agent][category]`; missing entries are left blank. Writes a PNG to `path`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    agents = list(rates)
    width = 0.8 / max(1, len(agents))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(categories) + 1.5), 3.2), dpi=110)
    x = np.arange(len(categories))
    for i, agent in enumerate(agents):
        vals, lows, highs = [], [], []
        for c in categories:
            r = rates[agent].get(c)
            if r is None or r.trials == 0:
                vals.append(np.nan)
                lows.append(0.0)
                highs.append(0.0)
                continue
            lo, hi = r.interval
            vals.append(100 * r.rate)
            lows.append(100 * (r.rate - lo))
            highs.append(100 * (hi - r.rate))
        pos = x - 0.4 + width * (i + 0.5)
        ax.bar(pos, vals, width, label=agent, yerr=[lows, highs], capsize=3, alpha=0.85)
        for p, v in zip(pos, vals, strict=True):
            if not np.isnan(v):
                ax.text(p, 1.5, f"{v:.0f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, categories, rotation=20 if len(categories) > 5 else 0)
    ax.set_ylim(0, 118)  # headroom for the legend above the 100% bars
    ax.set_yticks(range(0, 101, 20))
    ax.set_ylabel("success rate (%)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper center", ncol=max(1, len(agents)), frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _rate_table(results: list[EpisodeResult], key: str, agents: list[str]) -> list[str]:
    per_agent = {a: group_rates([r for r in results if r.agent == a], key) for a in agents}
    cats = _categories(results, key)
    lines = [f"| {key.replace('_', ' ')} | " + " | ".join(agents) + " |"]
    lines.append("|---" * (len(agents) + 1) + "|")
    for c in cats:
        lines.append(f"| {c} | " + " | ".join(str(per_agent[a].get(c, Rate(0, 0))) for a in agents) + " |")
    return lines


def against_first(results: list[EpisodeResult], key: str, agent: str) -> dict[str, Paired]:
    """Each value of the variation `key` but the first (the training condition: green cloth,
    easy light, training objects) against the first, for one agent, episode by episode on
    the same task and seed: what the variation costs, paired."""
    cats = _categories(results, key)
    by = {c: [r for r in results if r.agent == agent and value_of(r, key) == c] for c in cats}
    return {c: paired(by[cats[0]], by[c], key=lambda r: (r.task, r.seed)) for c in cats[1:]}


def _against_first_table(results: list[EpisodeResult], key: str, agents: list[str]) -> list[str]:
    cats = _categories(results, key)
    if len(cats) < 2:
        return []
    per_agent = {a: against_first(results, key, a) for a in agents}
    lines = [f"Against {cats[0]} on the same task and seed (gained / lost, sign test p):", "",
             f"| {key.replace('_', ' ')} | " + " | ".join(agents) + " |", "|---" * (len(agents) + 1) + "|"]
    for c in cats[1:]:
        pairs = [per_agent[a][c] for a in agents]
        lines.append(f"| {c} | " + " | ".join(f"{p.gained} / {p.lost}, p = {p.p:.2f}" if p.episodes else "-"
                                                 for p in pairs) + " |")
    return [*lines, ""]


def _chart(results: list[EpisodeResult], key: str, agents: list[str], out: Path, name: str) -> str:
    per_agent = {a: group_rates([r for r in results if r.agent == a], key) for a in agents}
    cats = _categories(results, key)
    rel = f"{FIGURES_DIR}/{name}.png"
    bar_chart(per_agent, cats, TITLES.get(key, key), out / rel)
    return f"![{TITLES.get(key, key)}]({rel})"


def headline(results: list[EpisodeResult], agents: list[str]) -> str:
    """One plain sentence: what the policy reached and how the expert did on the same seeds."""
    policy = [a for a in agents if a != "expert"]
    parts = []
    for a in policy:
        r = rate_of(x for x in results if x.agent == a)
        lo, hi = r.interval
        parts.append(
            f"The policy `{a}` succeeded in **{r.successes} of {r.trials}** evaluation episodes "
            f"({100 * r.rate:.0f}%, 95% interval {100 * lo:.0f}-{100 * hi:.0f}%)."
        )
    if "expert" in agents:
        r = rate_of(x for x in results if x.agent == "expert")
        parts.append(
            f"The scripted expert, on the same scenes and seeds, succeeded in **{r.successes} of "
            f"{r.trials}** ({100 * r.rate:.0f}%)."
        )
    return " ".join(parts) if parts else "No episodes."


def _overall_table(results: list[EpisodeResult], agents: list[str]) -> list[str]:
    lines = [
        "| agent | success (95% interval) | policy latency per step | local-mode steps | re-plans per episode | crashed |",
        "|---|---|---|---|---|---|",
    ]
    for a in agents:
        rs = [r for r in results if r.agent == a]
        steps = sum(r.steps for r in rs)
        lat = f"{1000 * sum(r.latency_s for r in rs) / steps:.1f} ms" if steps else "-"
        local = f"{100 * sum(r.local_steps for r in rs) / steps:.0f}%" if steps else "-"
        replans = f"{sum(r.replans for r in rs) / len(rs):.1f}" if rs else "-"
        errors = sum(1 for r in rs if r.extra.get("error"))
        lines.append(f"| {a} | {rate_of(rs)} | {lat} | {local} | {replans} | {errors} |")
    return lines


def _videos(results: list[EpisodeResult], out: Path, per_kind: int) -> list[str]:
    """Links to the recorded rollouts that are there (kept results drop their videos)."""
    lines = []
    kept = [r for r in results if r.video and (out / r.video).is_file()]
    for a in agents_of(results):
        for success in (True, False):
            chosen = [r for r in kept if r.agent == a and r.success == success][:per_kind]
            if not chosen:
                continue
            lines.append(f"**{a}, {'successes' if success else 'failures'}**\n")
            for r in chosen:
                v = r.variation
                label = f"{r.task} seed {r.seed} ({v.lighting}, {v.background}, {v.object_set}, clutter {v.clutter}, table {v.table_height})"
                thumb = Path(r.video).with_suffix(".png")
                if (out / thumb).is_file():
                    lines.append(f"[![{label}]({thumb.as_posix()})]({r.video}) ")
                lines.append(f"- [{label}]({r.video}): {r.steps} steps, {r.local_steps} local\n")
    if lines:
        lines.insert(
            0,
            "Frames show the left global view with the predicted gaze (cross), the fovea "
            "window (square) and the current mode (G = global, L = local).\n",
        )
    return lines


def _stages(results: list[EpisodeResult], meta: dict) -> dict:
    """Failure stages, measured against the expert on the same seeds: none without it (every
    failure would land at the last stage, `task`, which says nothing)."""
    if not any(r.agent == "expert" for r in results):
        return {}
    try:
        height, width = (int(v) for v in str(meta.get("image size", "")).split("x"))
    except ValueError:
        return {}
    return failure_stages(results, StageSettings(width, height))


def render_report(out_dir: str | Path, videos_per_kind: int = 3) -> Path:
    """Write `out_dir/report.md` (and `out_dir/figures/*.png`) from `out_dir/results.json`."""
    out = Path(out_dir)
    results, meta = load_results(out)
    agents = agents_of(results)
    md = ["# daa evaluation report", "", headline(results, agents), ""]
    if meta:
        md += ["| setting | value |", "|---|---|"]
        md += [f"| {k} | {v} |" for k, v in meta.items() if not isinstance(v, dict | list)]
        md.append("")
    md += ["## Overall", "", *_overall_table(results, agents), ""]
    md += ["## Per task", "", *_rate_table(results, "task", agents), ""]
    stages = _stages(results, meta)
    if stages:
        md += ["## Where the failures happen", "",
               "Each failed episode counted at the first stage where it parted from the scripted "
               "expert on the same seed (`daa.eval.stages`).", "", *stage_table(stages), ""]
    md += ["## Per task group", "", _chart(results, "task_group", agents, out, "task_group"), ""]
    md += [*_rate_table(results, "task_group", agents), ""]
    for exp, key in EXPERIMENT_KEY.items():
        rs = [r for r in results if r.experiment == exp]
        if not rs:
            continue
        md += [f"## {TITLES[key]} (experiment `{exp}`)", "", _chart(rs, key, agents, out, exp), ""]
        md += [*_rate_table(rs, key, agents), "", *_against_first_table(rs, key, agents)]
    vids = _videos(results, out, videos_per_kind)
    if vids:
        md += ["## Rollout videos", "", *vids, ""]
    elif any(r.video for r in results):
        md += ["## Rollout videos", "", "Recorded, and not kept beside these results (the tree "
               "keeps results.json, tables and figures): the evaluation's command records them again.", ""]
    md += [
        "Rates are successes / trials with 95% Wilson score intervals. Evaluation seeds come "
        "from a range never used for training data (see docs/evaluation.md).",
        "",
    ]
    path = out / REPORT_FILE
    path.write_text("\n".join(md))
    return path
