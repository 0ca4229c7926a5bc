"""`daa reference`: train the shipped reference policy, reproducibly, and record how.

Two library calls (`daa.sim.generate.generate`, `daa.train.apart.train_parallel`: the gaze
predictor, the policy and the ensemble's further members, two processes at once) with the
best recipe measured in docs/training.md §7 as defaults (48 demonstrations per task with 1 cm
command noise, the policy 10 epochs with a chunk of 10 local steps and the velocity input,
the gaze predictor 6 on views shifted by up to 15%), then `ship`: the files evaluation needs (config, normaliser, gaze and
policy weights; no optimiser state) copied into `models/reference/` with
`provenance.json` beside them (commit, command, data seeds, wall time, machine). With
`members` > 1 the policy is trained again with other seeds and the runs ship as one
ensemble (`members/seedK/`, listed in `ensemble.json`; `daa.eval.policies.EnsemblePolicy`).
`daa demo` evaluates that folder next to the policy it trains from scratch.
A call on a work folder that holds finished stages resumes: they are not redone, and the
provenance says which were found.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from daa.cliargs import add_recipe_arguments
from daa.config import REFERENCE_DIR
from daa.errors import ConfigError

SHIPPED_FILES = ("config.json", "normalizer.json", "normalizer.safetensors", "run.json",
                 "checkpoint/trainer.json", "checkpoint/gaze.safetensors", "checkpoint/policy.safetensors")
"""What `load_models` reads from a run: enough to evaluate, too little to resume. The
gaze predictor's weights come from the gaze run, the rest from the policy run."""
GAZE_WEIGHTS = "checkpoint/gaze.safetensors"
POLICY_WEIGHTS = "checkpoint/policy.safetensors"
FACTS = ("steps", "epochs", "train_loss", "val_loss", "samples_per_s", "wall_time_s")
"""What the provenance records of each training (from its `RunResult`)."""
MEMBER_FILES = tuple(f for f in SHIPPED_FILES if f != GAZE_WEIGHTS)
"""What an ensemble member ships: its policy (it looks with the reference's gaze)."""


@dataclass
class ReferenceConfig:
    """The reference recipe (defaults: the best measured one that fits 2.5 h on 2 cores)."""

    out: Path = Path("reference-run")
    """Work folder: `data/` (the demonstrations) and `run/` (the training run)."""
    ship: Path | None = REFERENCE_DIR
    """Where the evaluation files and provenance go (None = leave them in `out/run`)."""
    tasks: tuple[str, ...] = ()
    """Simulator tasks (empty = the six base groups, `daa.sim.BASE_TASKS`)."""
    train_episodes: int = 48
    """Demonstrations per task."""
    height: int = 180
    """Image height the policy is trained (and must be evaluated) at."""
    width: int = 320
    """Image width."""
    recipe: str = "reference"
    """What is trained: a named recipe (`daa.config.RECIPES`; the measured best that fits
    2.5 h on 2 cores, docs/training.md §7), a preset or a config file."""
    epochs: int = 10
    """Policy training epochs."""
    members: int = 4
    """Policies trained alike, with `train.seed` 0, 1, ..., and shipped as one ensemble
    whose plans are averaged: the mean of several draws of one recipe fails less often
    than any one draw (measured in docs/training.md §7)."""
    gaze_epochs: int = 6
    """Gaze predictor training epochs, in a second process beside the policy's
    (`daa.train.apart`); on shifted views its validation loss still falls at 6."""
    noise: float = 0.01
    """DART-style command noise (m) while the expert reaches."""
    seed: int = 0
    """Data generation seed (evaluation seeds start at 2^31 and never meet it)."""
    workers: int = 2
    """Simulator worker processes."""
    processes: int = 2
    """Trainings at once, one process each (`daa.train.apart.train_parallel`): the first
    policy and the gaze predictor start, each member as soon as one of them ends."""
    threads: int = 1
    """Torch CPU threads of each training process."""
    device: str = "cpu"
    """Torch device."""
    overrides: list[str] = field(default_factory=list)
    """Config overrides `section.field=value` applied on top of the recipe (`--set`)."""

    def __post_init__(self):
        self.out = Path(self.out)
        for name in ("train_episodes", "height", "width", "epochs", "members", "gaze_epochs", "workers",
                     "processes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"reference {name} must be >= 1, got {getattr(self, name)}")
        if self.noise < 0:
            raise ConfigError(f"reference noise must be >= 0 (metres), got {self.noise}")


SOURCE_ROOT = Path(__file__).resolve().parents[2]


def git_commit(repo: Path = SOURCE_ROOT) -> str | None:
    """The source commit (with `+dirty` when the tree has changes), or None outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


def machine() -> dict:
    """What the numbers were measured on."""
    import torch

    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__,
            "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None}


def ship(run: Path, dest: Path, provenance: dict, gaze_run: Path | None = None,
         members: dict[str, Path] | None = None) -> Path:
    """Copy the evaluation files of `run` (the gaze predictor's from `gaze_run` when the two
    trained apart, with its recorded SHA-256 and its config's `gaze` section), of each
    ensemble member (name -> run: its policy, in `members/NAME/`, listed in
    `ensemble.json`) and `provenance.json` into `dest` (replaced whole, through a temporary
    sibling, so an interrupted copy never leaves a half reference)."""
    from daa.eval.policies import ENSEMBLE_FILE
    from daa.train.checkpoint import CHECKSUMS

    if gaze_run is not None:
        _check_gaze_fits(run, gaze_run)
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    for rel in SHIPPED_FILES:
        source = gaze_run if gaze_run is not None and rel == GAZE_WEIGHTS else run
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source / rel, tmp / rel)
    if gaze_run is not None:
        state = json.loads((tmp / "checkpoint/trainer.json").read_text())
        gaze_sums = json.loads((gaze_run / "checkpoint/trainer.json").read_text()).get(CHECKSUMS)
        name = Path(GAZE_WEIGHTS).name
        if state.get(CHECKSUMS) is not None and gaze_sums is not None:
            state[CHECKSUMS][name] = gaze_sums[name]
        state["parts"] = sorted({*state.get("parts", []), "gaze"})
        (tmp / "checkpoint/trainer.json").write_text(json.dumps(state, indent=1) + "\n")
        config = json.loads((tmp / "config.json").read_text())
        config["gaze"] = json.loads((gaze_run / "config.json").read_text()).get("gaze", {})
        (tmp / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    for name, member in (members or {}).items():
        for rel in MEMBER_FILES:
            (tmp / "members" / name / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(member / rel, tmp / "members" / name / rel)
        _share_frozen(tmp / "members" / name, tmp)
    if members:
        listed = {"members": [f"members/{name}" for name in members]}
        (tmp / ENSEMBLE_FILE).write_text(json.dumps(listed, indent=1) + "\n")
    (tmp / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)
    return dest


def _share_frozen(member: Path, first: Path) -> None:
    """Store only what a shipped member's policy does not share with the first's: the frozen
    ImageNet backbone is the same in every member (4.85 of each one's 5.7 MiB). The member's
    trainer.json then records the new file's SHA-256."""
    from daa.checksum import sha256_file
    from daa.train.checkpoint import CHECKSUMS, read_tensors, save_tensors_sharing

    weights, state_file = member / POLICY_WEIGHTS, member / "checkpoint/trainer.json"
    state = json.loads(state_file.read_text())
    tensors = read_tensors(weights, (state.get(CHECKSUMS) or {}).get(weights.name))  # as trained
    save_tensors_sharing(tensors, weights.with_suffix(".tmp"), first / POLICY_WEIGHTS)
    weights.with_suffix(".tmp").replace(weights)
    if state.get(CHECKSUMS) is not None:
        state[CHECKSUMS][weights.name] = sha256_file(weights)
    state_file.write_text(json.dumps(state, indent=1) + "\n")


def _check_gaze_fits(run: Path, gaze_run: Path) -> None:
    """The gaze run's predictor may differ from the policy run's config in its own section
    (which the shipped config then takes), but it must read the same language embeddings
    (compared as parsed) and, where it reads the arm states, states normalised as the
    shipped normaliser (the policy run's) does."""
    from daa.config import DaaConfig
    from daa.data.normalize import Normalizer

    cfg = json.loads((run / "config.json").read_text())
    other = json.loads((gaze_run / "config.json").read_text())
    ours, theirs = (DaaConfig.from_dict({"language": c.get("language", {})}).language for c in (cfg, other))
    if ours != theirs:
        raise ConfigError(f"{gaze_run}: its language config differs from {run}'s; the two "
                          "runs cannot ship as one reference")
    reads_states = DaaConfig.from_dict({"gaze": other.get("gaze", {})}).gaze.state_input
    if reads_states and not Normalizer.load(run).same_states(Normalizer.load(gaze_run)):
        raise ConfigError(f"{gaze_run}: its gaze predictor reads arm states normalised by "
                          f"statistics other than {run}'s (another dataset); the reference "
                          "ships one normaliser, so train both on the same data")


def run_reference(cfg: ReferenceConfig, argv: list[str] | None = None, progress: bool = True) -> dict:
    """Generate, train, ship; returns the provenance written beside the weights."""
    import torch

    from daa.config import config_named
    from daa.pipeline import Pipeline, all_finished, generate_demonstrations
    from daa.sim import BASE_TASKS
    from daa.train.apart import Training, train_parallel

    commit = git_commit()  # what runs is the code of the start, not of the end
    command = " ".join(["daa", "reference", *(argv if argv is not None else sys.argv[2:])])
    tasks = list(cfg.tasks or BASE_TASKS)
    data, run, gaze_run = cfg.out / "data", cfg.out / "run", cfg.out / "run-gaze"
    model_cfg = config_named(cfg.recipe).override(cfg.overrides)
    seeds = [model_cfg.train.seed + k for k in range(1, cfg.members)]
    members = {f"seed{s}": cfg.out / f"run-seed{s}" for s in seeds}
    found = [p.name for p in (data, run, gaze_run, *members.values()) if p.exists()]
    pipe = Pipeline(cfg.out, 3 if cfg.ship is not None else 2)
    with pipe.stage("generate", f"{cfg.train_episodes} expert demonstrations per task "
                    f"({', '.join(tasks)}) at {cfg.width}x{cfg.height}") as stage:
        generate_demonstrations(stage, data, tasks, cfg.train_episodes, workers=cfg.workers, seed=cfg.seed,
                                height=cfg.height, width=cfg.width, noise=cfg.noise, command=command,
                                progress=progress)
    trainings = {"policy": Training(model_cfg, run, "policy", cfg.epochs),
                 "gaze": Training(model_cfg, gaze_run, "gaze", cfg.gaze_epochs)}
    for s in seeds:
        trainings[f"seed{s}"] = Training(model_cfg.override([f"train.seed={s}"]), members[f"seed{s}"],
                                         "policy", cfg.epochs)
    with pipe.stage("train", f"training the gaze predictor and {cfg.members} policies, "
                    f"{cfg.processes} at once") as stage:
        if all_finished(t.run for t in trainings.values()):
            stage.reused()
        trained = train_parallel(trainings, data, cfg.processes, device=cfg.device, threads=cfg.threads,
                                 progress=progress)
    result = trained["policy"]
    member_facts = {f"seed{s}": {"seed": s, **{k: trained[f"seed{s}"].get(k) for k in FACTS}} for s in seeds}
    provenance = {
        "commit": commit,
        "command": command,
        "recipe": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
        "data": {"tasks": tasks, "episodes_per_task": cfg.train_episodes, "seed": cfg.seed,
                 "noise_m": cfg.noise},
        "training": {k: result.get(k) for k in FACTS},
        "gaze_training": {k: trained["gaze"].get(k) for k in FACTS},
        "members": member_facts,
        "resumed": found,
        "torch_version": torch.__version__,
        "wall_time_s": pipe.wall_s(),
        "machine": machine(),
    }  # what the policy learned from (image size, stiffness, seeds, lengths) is run.json's `data`
    if cfg.ship is None:
        (run / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")
        return provenance
    with pipe.stage("ship", f"shipping the reference to {cfg.ship}", resumes=False):
        dest = ship(run, cfg.ship, provenance, gaze_run, members)
        from daa.eval.card import write_card

        write_card(dest)  # `daa card DEST --eval ...` adds its evaluations
        size = sum(f.stat().st_size for f in dest.rglob("*") if f.is_file())
        print(f"reference policy: {dest} ({size / 2**20:.1f} MiB)")
    return provenance


def register(subparsers: argparse._SubParsersAction) -> None:
    d = ReferenceConfig()
    p = subparsers.add_parser(
        "reference", help="train the reference policy and ship it with its provenance",
        description="Generate demonstrations, train the reference recipe and copy the weights, "
        "with provenance.json, into models/reference (what `daa demo` evaluates beside its own run).",
    )
    p.add_argument("--out", type=Path, default=d.out, help=f"work folder (default {d.out})")
    p.add_argument("--ship", type=Path, default=d.ship, help="where the reference goes (default models/reference)")
    p.add_argument("--no-ship", action="store_true", help="keep the run in --out only")
    add_recipe_arguments(p, d)
    p.add_argument("--epochs", type=int, default=d.epochs, help=f"policy training epochs (default {d.epochs})")
    p.add_argument("--members", type=int, default=d.members,
                   help=f"policies trained with seeds 0..N-1 and shipped as one ensemble (default {d.members})")
    p.add_argument("--gaze-epochs", type=int, default=d.gaze_epochs,
                   help=f"gaze predictor training epochs (default {d.gaze_epochs})")
    p.add_argument("--processes", type=int, default=d.processes,
                   help=f"trainings at once, one process each (default {d.processes}: one per core here)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cfg = ReferenceConfig(
        out=args.out, ship=None if args.no_ship else args.ship, tasks=tuple(args.tasks or ()),
        train_episodes=args.train_episodes, height=args.height, width=args.width, recipe=args.config,
        epochs=args.epochs, members=args.members, gaze_epochs=args.gaze_epochs, noise=args.noise, seed=args.seed,
        workers=args.workers, processes=args.processes, threads=args.threads, device=args.device,
        overrides=list(args.set),
    )
    from daa.logs import Done

    prov = run_reference(cfg, progress=not args.no_progress)
    members = 1 + len(prov.get("members") or {})
    return Done(str(cfg.ship or cfg.out), f"{members} polic{'ies' if members > 1 else 'y'} of "
                f"{prov['training'].get('steps')} steps on {prov['data']['episodes_per_task']} "
                "demonstrations per task")
