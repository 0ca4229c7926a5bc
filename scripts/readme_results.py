"""Print the README's results tables from the runs' own outputs.

    python scripts/readme_results.py demo > /tmp/results.md
    python scripts/readme_results.py --eval EVAL_DIR [EVAL_DIR ...]
    python scripts/readme_results.py --paired A_DIR:AGENT B_DIR:AGENT [A_DIR:AGENT B_DIR:AGENT ...]

The first reads a demo folder's `demo.json` (rates, timings, training) and
`eval/results.json` (per-task rates and the failure stages); `--eval` prints one row per
agent of each evaluation folder's `results.json` (overall and per task), so the README's
numbers are never typed by hand. `--paired` pools pairs of evaluations run on the same
seeds (agent A, then agent B) into one row per agent and the paired count of episodes B
gained and lost, with the two-sided sign test.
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
    recipe = demo["config"].get("recipe") or demo["config"].get("preset")  # older demos named the preset
    print("| stage | result | wall time |\n|---|---|---|")
    print(f"| generate | {demo['config']['train_episodes']} demonstrations per task | "
          f"{t['generate_s'] / 60:.1f} min |")
    if "gaze_training" in demo:  # the two networks trained apart (daa.train.apart)
        g = demo["gaze_training"]
        print(f"| train `{recipe}` | policy {tr['steps']:,} steps ({tr['epochs']:g} "
              f"epochs, {tr['samples_per_s']:.0f} samples/s), validation loss {tr['val_loss']['total']:.2f}; "
              f"beside it the gaze predictor {g['steps']:,} steps ({g['epochs']:g} epochs, "
              f"{g['samples_per_s']:.0f} samples/s), validation loss {g['val_loss']['total']:.2f} | "
              f"{t['train_s'] / 60:.1f} min |")
    else:
        print(f"| train `{recipe}` | {tr['steps']:,} steps ({tr['epochs']:g} epochs), "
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


def _episodes(where: str) -> dict[tuple[str, int, str], bool]:
    """(task, seed, experiment) -> success of one agent, from 'DIR:AGENT'."""
    folder, agent = where.rsplit(":", 1)
    results = json.loads((Path(folder) / "results.json").read_text())
    got = {(e["task"], e["seed"], e["experiment"]): bool(e["success"])
           for e in results["episodes"] if e["agent"] == agent}
    if not got:
        raise SystemExit(f"{folder}: no episodes of agent {agent!r}")
    return got


def paired_table(pairs: list[str]) -> None:
    """Agents A and B pooled over pairs of evaluations on the same seeds, and what B changed."""
    from daa.eval.metrics import sign_test, wilson_interval

    if len(pairs) % 2:
        raise SystemExit("--paired takes A_DIR:AGENT B_DIR:AGENT pairs")
    a, b = {}, {}
    for i in range(0, len(pairs), 2):
        ea, eb = _episodes(pairs[i]), _episodes(pairs[i + 1])
        if ea.keys() != eb.keys():
            raise SystemExit(f"{pairs[i]} and {pairs[i + 1]}: not the same episodes")
        a |= {(i, *k): v for k, v in ea.items()}
        b |= {(i, *k): v for k, v in eb.items()}
    tasks = sorted({k[1] for k in a})
    print("| agent | success (95% interval) | " + " | ".join(tasks) + " |")
    print("|---|---|" + "---|" * len(tasks))
    for label, runs in (("A", a), ("B", b)):
        k, n = sum(runs.values()), len(runs)
        lo, hi = wilson_interval(k, n)
        cells = [f"{sum(v for key, v in runs.items() if key[1] == t)}/"
                 f"{sum(key[1] == t for key in runs)}" for t in tasks]
        name = ", ".join(dict.fromkeys(w.rsplit(":", 1)[1] for w in pairs[label == "B"::2]))
        print(f"| {label}: {name} | {k}/{n} ({100 * lo:.0f}-{100 * hi:.0f}%) | " + " | ".join(cells) + " |")
    gained = sum(b[k] and not a[k] for k in a)
    lost = sum(a[k] and not b[k] for k in a)
    p = sign_test(gained, lost)
    print(f"\nB against A on the same {len(a)} episodes: {gained} gained, {lost} lost "
          f"(two-sided sign test p {'< 0.001' if p < 0.001 else f'= {p:.2f}'})")


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--eval":
        agents_table(sys.argv[2:])
    elif len(sys.argv) > 2 and sys.argv[1] == "--paired":
        paired_table(sys.argv[2:])
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else "demo")
