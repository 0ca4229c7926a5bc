"""Paired per-seed comparison of evaluations: `python paired.py RESULTS.json:AGENT ...`.

Prints each agent's successes (overall and per task) and, against the first, the episodes
gained and lost on the same (task, seed) with a two-sided sign test.
"""

import json
import sys
from collections import Counter
from math import comb


def outcomes(arg: str) -> dict[tuple[str, int], bool]:
    path, agent = arg.rsplit(":", 1)
    with open(path) as f:
        episodes = json.load(f)["episodes"]
    return {(e["task"], e["seed"]): bool(e["success"]) for e in episodes if e["agent"] == agent}


def sign_p(gained: int, lost: int) -> float:
    n = gained + lost
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(comb(n, i) for i in range(min(gained, lost) + 1)) / 2**n)


def main(args: list[str]) -> None:
    base = outcomes(args[0])
    for arg in args:
        runs = outcomes(arg)
        per_task = Counter(t for (t, _), ok in runs.items() if ok)
        tasks = sorted({t for t, _ in runs})
        line = f"{arg}: {sum(runs.values())}/{len(runs)} " + " ".join(f"{t} {per_task[t]}" for t in tasks)
        if arg != args[0]:
            both = set(runs) & set(base)
            gained = sum(runs[k] and not base[k] for k in both)
            lost = sum(base[k] and not runs[k] for k in both)
            line += f"  | vs first: +{gained} -{lost} (sign p={sign_p(gained, lost):.2f})"
        print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
