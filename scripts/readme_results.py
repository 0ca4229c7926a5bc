"""Print the README's results tables from the runs' own outputs.

    python scripts/readme_results.py demo > /tmp/results.md
    python scripts/readme_results.py --eval EVAL_DIR [EVAL_DIR ...]

The first reads a demo folder's `demo.json` (rates, timings, training) and
`eval/results.json` (per-task rates and the failure stages); `--eval` prints one row per
agent of each evaluation folder's `results.json` (overall and per task), so the README's
numbers are never typed by hand.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def pct(rate: dict) -> str:
    lo, hi = rate["ci95"]
    return (f"{rate['successes']} of {rate['trials']} ({100 * rate['rate']:.0f}%, "
            f"95% interval {100 * lo:.0f}-{100 * hi:.0f}%)")


def horizons(steps) -> str:
    """'59 (grasp) to 99 (bottle, move-bowl) steps' from the task -> horizon map."""
    if not isinstance(steps, dict) or not steps:
        return f"{steps} steps"
    lo, hi = min(steps.values()), max(steps.values())
    name = lambda v: ", ".join(t for t, n in steps.items() if n == v)  # noqa: E731
    return f"{lo} ({name(lo)}) to {hi} ({name(hi)}) steps"


def main(folder: str) -> None:
    root = Path(folder)
    demo = json.loads((root / "demo.json").read_text())
    results = json.loads((root / "eval" / "results.json").read_text())
    t, tr, s = demo["timings_s"], demo["training"], demo["success"]
    print("| stage | result | wall time |\n|---|---|---|")
    print(f"| generate | {demo['config']['train_episodes']} demonstrations per task | "
          f"{t['generate_s'] / 60:.1f} min |")
    if "gaze_training" in demo:  # the two networks trained apart (daa.train.apart)
        g = demo["gaze_training"]
        print(f"| train `{demo['config']['preset']}` | policy {tr['steps']:,} steps ({tr['epochs']:g} "
              f"epochs, {tr['samples_per_s']:.0f} samples/s), validation loss {tr['val_loss']['total']:.2f}; "
              f"beside it the gaze predictor {g['steps']:,} steps ({g['epochs']:g} epochs, "
              f"{g['samples_per_s']:.0f} samples/s), validation loss {g['val_loss']['total']:.2f} | "
              f"{t['train_s'] / 60:.1f} min |")
    else:
        print(f"| train `{demo['config']['preset']}` | {tr['steps']:,} steps ({tr['epochs']:g} epochs), "
              f"{tr['samples_per_s']:.0f} samples/s; validation loss {tr['val_loss']['total']:.2f} "
              f"(gaze {tr['val_loss']['gaze']:.2f}) | {t['train_s'] / 60:.1f} min |")
    ref = f"; the shipped reference {pct(s['reference'])}" if "reference" in s else ""
    print(f"| evaluate | **policy {pct(s['daa'])}**{ref}; expert {pct(s['expert'])} on the same seeds; "
          f"horizons {horizons(results['meta'].get('max steps'))} | {t['eval_s'] / 60:.1f} min |")
    print(f"| total | | **{t['total_s'] / 60:.1f} min** |\n")
    summary = results["summary"]
    agents = [a for a in ("daa", "reference") if a in results.get("stages", {})]
    print("| agent | task | success | expert | first-step gaze error | switch point vs expert | failed at |")
    print("|---|---|---|---|---|---|---|")
    for agent in agents:
        name = "policy" if agent == "daa" else agent
        for task, row in results["stages"][agent].items():
            p, e = summary[agent]["by_task"][task], summary["expert"]["by_task"][task]
            where = ", ".join(f"{k} {row[k]}" for k in ("crash", "gaze", "reach", "grasp", "task") if row[k])
            g = "-" if row["gaze_error_px"] is None else f"{row['gaze_error_px']:.0f} px"
            d = "-" if row["switch_distance_mm"] is None else f"{row['switch_distance_mm']:.0f} mm"
            print(f"| {name} | {task} | {p['successes']}/{p['trials']} | {e['successes']}/{e['trials']} | "
                  f"{g} | {d} | {where or '-'} |")


def agents_table(folders: list[str]) -> None:
    """One row per agent of each evaluation: success overall and per task."""
    rows, tasks = [], []
    for folder in folders:
        results = json.loads((Path(folder) / "results.json").read_text())
        for agent, summary in results["summary"].items():
            rows.append((folder, agent, summary))
            tasks += [t for t in summary["by_task"] if t not in tasks]
    print("| evaluation | agent | success (95% interval) | " + " | ".join(tasks) + " |")
    print("|---|---|---|" + "---|" * len(tasks))
    for folder, agent, summary in rows:
        o = summary["overall"]
        lo, hi = o["ci95"]
        cells = [f"{summary['by_task'][t]['successes']}/{summary['by_task'][t]['trials']}"
                 if t in summary["by_task"] else "-" for t in tasks]
        print(f"| `{Path(folder).name}` | {agent} | {o['successes']}/{o['trials']} "
              f"({100 * lo:.0f}-{100 * hi:.0f}%) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--eval":
        agents_table(sys.argv[2:])
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else "demo")
