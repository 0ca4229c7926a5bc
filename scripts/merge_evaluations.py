"""Pool agents of several evaluations on the same kind of seeds into one results folder.

    python scripts/merge_evaluations.py OUT DIR:AGENT[=NAME] [DIR:AGENT[=NAME] ...] [--tasks T ...]

Each DIR:AGENT takes that agent's episodes from DIR/results.json, under NAME if given
(several evaluations of one agent on disjoint seed sets pool under one name). OUT gets
`results.json` and, by `daa.eval.report.render_report`, `report.md` with the paper-style
bars (one per agent and task group, 95% Wilson intervals); video links point back into the
source folders. `--tasks` keeps only those tasks' episodes (a comparison some agents ran
on fewer tasks). The comparison figures of README and docs are drawn this way from the
evaluations' own files.
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from daa.eval.metrics import episode_key
from daa.eval.report import render_report
from daa.eval.results import load_results, save_results


def merge(out: Path, sources: list[str], tasks: list[str] | None = None) -> Path:
    episodes, metas, seen = [], {}, set()
    for item in sources:
        where, _, name = item.partition("=")
        folder, _, agent = where.rpartition(":")
        if not folder:
            raise SystemExit(f"{item}: expected DIR:AGENT[=NAME]")
        results, meta = load_results(folder)
        chosen = [r for r in results if r.agent == agent and (not tasks or r.task in tasks)]
        if not chosen:
            raise SystemExit(f"{folder}: no episodes of agent {agent!r}")
        name = name or agent
        rel = Path(os.path.relpath(folder, out))
        for r in chosen:
            key = (name, *episode_key(r))
            if key in seen:
                raise SystemExit(f"{item}: agent {name!r} ran {r.task} seed {r.seed} twice")
            seen.add(key)
            episodes.append(replace(r, agent=name, video=(rel / r.video).as_posix() if r.video else ""))
        metas.setdefault("image size", meta.get("image size"))
        metas[f"source of {name}"] = ", ".join(filter(None, [metas.get(f"source of {name}"), where]))
    save_results(out, episodes, metas)
    return render_report(out)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    args, tasks = sys.argv[2:], None
    if "--tasks" in args:
        at = args.index("--tasks")
        args, tasks = args[:at], args[at + 1:]
    print(merge(Path(sys.argv[1]), args, tasks))
