"""The stages of every end-to-end command (`daa demo`, `daa reference`, `daa experiment`):
generate demonstrations, train, evaluate, report, in one work folder.

Generation and training resume from what the folder holds (the generator skips finished
seeds, a training resumes from its checkpoint or is found finished). `stages.json` keeps
each stage's wall time: a resuming stage's (an experiment's evaluation too, which keeps each
agent's finished episodes) summed over the runs that did its work, a stage that redoes all
its work each run (the demo's evaluation, a report) the last run's; so a run
resumed after a stop reports the seconds its stages really took, not the seconds it took
to find them done. A stop is Ctrl-C or SIGTERM (`daa.cli.stops_on_sigterm`: what a session
or a scheduler sends at its end); a job killed outright (SIGKILL) loses its stopped stage's
seconds.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

STAGES_FILE = "stages.json"


class Stage:
    """One stage as it runs: it says when it found its work already done."""

    def __init__(self) -> None:
        self.did_work = True

    def reused(self) -> None:
        """Nothing was left to do: this run's seconds are not the stage's."""
        self.did_work = False


class Pipeline:
    """Numbered, timed stages in `out`, their wall times kept in `out/stages.json`."""

    def __init__(self, out: Path, count: int):
        self.out, self.count, self.n = Path(out), count, 0
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / STAGES_FILE
        self.record: dict[str, dict] = json.loads(path.read_text()) if path.is_file() else {}

    @contextmanager
    def stage(self, name: str, title: str, resumes: bool = True) -> Iterator[Stage]:
        """Print `[n/N] title` and run the body; its seconds are added to the stage's record
        (`resumes`: the body carries on from where an earlier run stopped) unless it found
        everything done, or replace it (not `resumes`: the body does all its work anew)."""
        self.n += 1
        stage, t = Stage(), time.perf_counter()
        try:  # from before the title, so that a stop its reader sends is recorded
            print(f"\n[{self.n}/{self.count}] {title}", flush=True)
            yield stage
        finally:  # a stage stopped part way did that much of its work: a resume adds the rest
            seconds = time.perf_counter() - t
            entry = self.record.setdefault(name, {"wall_s": 0.0, "runs": 0})
            if not resumes:
                entry.update(wall_s=0.0, runs=0)
            if stage.did_work or not entry["runs"]:
                entry["wall_s"] = round(entry["wall_s"] + seconds, 1)
                entry["runs"] += 1
            tmp = self.out / f".{STAGES_FILE}.tmp"
            tmp.write_text(json.dumps(self.record, indent=1) + "\n")
            os.replace(tmp, self.out / STAGES_FILE)

    def wall_s(self) -> dict[str, float]:
        """Stage -> its seconds of real work, over every run of this folder."""
        return {name: entry["wall_s"] for name, entry in self.record.items()}


def generate_demonstrations(stage: Stage, data: Path, tasks: list[str], episodes: int, *,
                            workers: int, seed: int, height: int, width: int, noise: float,
                            command: str, progress: bool, antialias: bool | None = None,
                            variations: list[str] | None = None):
    """`daa generate` of the expert demonstrations into `data` (`variations`: its
    `--variations`), its table and first errors printed; the stage is reused when every
    episode was already there."""
    from daa.sim.generate import generate

    summary = generate(data, tasks, episodes, workers=workers, seed=seed, height=height, width=width,
                       progress=progress, noise=noise, command=command, antialias=antialias,
                       variations=variations)
    print(summary.table())
    for line in summary.errors[:5]:
        print(f"error: {line}")
    if not any(s.attempted for s in summary.tasks.values()):
        stage.reused()
    return summary


def all_finished(runs) -> bool:
    """Whether every training run folder holds its `run.json` (the trainer's last write)."""
    return all((Path(r) / "run.json").is_file() for r in runs)
