"""Prints table.md of this folder from hold/results.json and nohold/results.json.

The shipped reference (models/reference) with its gaze predictor's cell taken by arg-max
(agent `argmax`) or drawn from its heat map (agent `sampled`: a copy of the folder with
`gaze.sample = "sample"` in config.json), each with the controller's fixation hold
(`fixation_frac` 0.25, the default) and without it (0, the paper's: every prediction
followed). Commands (2-core CPU machine, 2026-12-24 at 9c5f78b):

    daa eval --agent argmax=models/reference --agent sampled=REF_SAMPLE --episodes 6 \
        --seed-base 2147488648 --horizon 100 --workers 2 --videos 0 --out hold
    (the same with --controller fixation_frac=0 --out nohold)
"""

import json
from math import comb
from pathlib import Path

HERE = Path(__file__).parent


def load(folder: str) -> dict:
    doc = json.loads((HERE / folder / "results.json").read_text())
    return {(e["agent"], e["task"], e["seed"]): e["success"] for e in doc["episodes"]}


def sign_test(gained: int, lost: int) -> float:
    m, k = gained + lost, min(gained, lost)
    return 1.0 if m == 0 else min(1.0, 2 * sum(comb(m, i) for i in range(k + 1)) / 2**m)


def main() -> None:
    hold, free = load("hold"), load("nohold")
    rows = {"arg-max, hold 0.25 (the default)": ("argmax", hold), "sampled, hold 0.25": ("sampled", hold),
            "arg-max, no hold": ("argmax", free), "sampled, no hold (the paper's)": ("sampled", free)}
    rows = {name: {k[1:]: v for k, v in runs.items() if k[0] == agent} for name, (agent, runs) in rows.items()}
    base = next(iter(rows.values()))
    tasks = sorted({k[0] for k in base})
    lines = ["| gaze | overall | " + " | ".join(tasks) + " | against the default (gained / lost, sign test) |",
             "|---|---|" + "---|" * len(tasks) + "---|"]
    for name, r in rows.items():
        per = [f"{sum(v for k, v in r.items() if k[0] == t)}/{sum(1 for k in r if k[0] == t)}" for t in tasks]
        gained = sum(1 for k in r if r[k] and not base[k])
        lost = sum(1 for k in r if base[k] and not r[k])
        against = "-" if r is base else f"{gained} / {lost}, p = {sign_test(gained, lost):.2f}"
        lines.append(f"| {name} | {sum(r.values())}/{len(r)} | " + " | ".join(per) + f" | {against} |")
    (HERE / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
