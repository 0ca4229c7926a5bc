"""`daa demo`, the main job: simulate data, train the `demo` recipe, evaluate it, write the report.

Four stages of `daa.pipeline`, each a library call shown with its own progress bar:

1. `daa.sim.generate.generate`: scripted-expert demonstrations in the simulator;
2. `daa.train.apart.train_apart`: the `demo` recipe's gaze predictor and policy (the
   `tiny` preset, `daa.config.RECIPES`), trained at once as two processes (`run-gaze/`,
   `run/`), one core each;
3. `daa.eval.runner.evaluate`: the trained policy and, on the same seeds, the scripted
   expert, through the same dual-action controller;
4. `daa.eval.report.render_report`: tables, charts and rollout videos.

Sized to finish on a 2-core CPU in about 20 minutes; a policy trained on so little
data for so few steps mostly fails, and the report says so next to the expert's rate.
Stages resume: existing episodes are kept, finished training runs are reused.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from daa.cliargs import add_horizon_argument, add_recipe_arguments
from daa.config import REFERENCE_DIR
from daa.data.facts import LEGACY_CONTROLLER_KP
from daa.errors import ConfigError


@dataclass
class DemoConfig:
    """What the demo runs. The defaults fit a 2-core CPU in about 20 minutes."""

    out: Path = Path("demo")
    """Folder of everything the demo writes: data/, run/, eval/ (with report.md)."""
    tasks: tuple[str, ...] = ()
    """Simulator tasks (empty = the six base groups, `daa.sim.BASE_TASKS`)."""
    train_episodes: int = 24
    """Expert demonstrations generated per task."""
    eval_episodes: int = 6
    """Evaluation episodes per task (each run by the policy and by the expert)."""
    height: int = 180
    """Rendered image height (pixels); data and evaluation use the same size."""
    width: int = 320
    """Rendered image width (pixels)."""
    recipe: str = "demo"
    """What is trained: a named recipe (`daa.config.RECIPES`; `demo` is the shipped
    reference's, its policy on cached vision features), a preset or a config file."""
    epochs: int | None = 20
    """Policy training epochs (None = the preset's). The gaze predictor and the policy
    train at once as two processes (`daa.train.apart`), each on one core, the policy for
    about as long as the gaze predictor takes for its `gaze_epochs`."""
    gaze_epochs: int | None = 4
    """Gaze predictor training epochs (None = the preset's); its validation loss is lowest
    after about four."""
    train_steps: int | None = None
    """Stop each training after this many optimiser steps (None = all epochs)."""
    max_steps: int | None = None
    """Control steps per evaluation episode before it counts as failed (None = 1.5 x the
    task's longest demonstration, `daa.eval.experiments.task_horizons`)."""
    workers: int = 2
    """Worker processes for generation and evaluation."""
    videos: int = 1
    """Evaluation episodes recorded per agent and task."""
    seed: int = 0
    """Seed of data generation (evaluation seeds are a disjoint range)."""
    noise: float = 0.01
    """DART-style command noise (m) while the expert records (`daa generate --noise`): 1 cm,
    which teaches recoveries and costs the expert no successes at the simulator's stiffness."""
    antialias: bool = False
    """Render with multisampling (`SimConfig.antialias`). Off, generation and the policy's
    evaluation render in about half the time on a software renderer; the fresh policy is
    evaluated on images like its data's, the shipped reference on antialiased ones like
    its own (docs/benchmarks.md)."""
    device: str = "cpu"
    """Torch device for training and evaluation."""
    threads: int = 1
    """Torch CPU threads of each of the two training processes (0 = torch's default). One,
    because on the 2-core machine the demo is sized for, two OpenMP threads trained the tiny
    preset 8x slower (2.9 against 22 samples/s) as soon as any other process wanted a core."""
    overrides: list[str] = field(default_factory=list)
    """Config overrides `section.field=value` applied on top of the recipe (`--set`)."""
    reference: Path | None = REFERENCE_DIR
    """A trained run evaluated beside the fresh one on the same seeds (None = none); it
    is skipped, with a line saying why, where it is missing or was trained at another
    image size or arm stiffness."""

    def __post_init__(self):
        self.out = Path(self.out)
        if self.noise < 0:
            raise ConfigError(f"demo noise must be >= 0 (metres), got {self.noise}")
        if self.threads < 0:
            raise ConfigError(f"demo threads must be >= 0, got {self.threads}")
        for name in ("train_episodes", "eval_episodes", "workers"):
            if getattr(self, name) < 1:
                raise ConfigError(f"demo {name} must be >= 1, got {getattr(self, name)}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ConfigError(f"demo max_steps must be >= 1, got {self.max_steps}")
        if self.train_steps is not None and self.train_steps < 1:
            raise ConfigError(f"demo train_steps must be >= 1, got {self.train_steps}")


def run_demo(cfg: DemoConfig, progress: bool = True) -> dict:
    """Run the four stages; returns (and writes to `out/demo.json`) what each reached and took."""
    from daa.config import config_named
    from daa.eval.metrics import rate_of
    from daa.eval.report import headline, render_report
    from daa.eval.runner import AgentSpec, evaluate
    from daa.eval.setup import plan_evaluation
    from daa.pipeline import Pipeline, all_finished, generate_demonstrations
    from daa.sim import BASE_TASKS
    from daa.train.apart import train_apart

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)  # per-reset warnings drown the bars
    tasks = list(cfg.tasks or BASE_TASKS)
    out = cfg.out
    pipe = Pipeline(out, 4)
    data, run, gaze_run, ev = out / "data", out / "run", out / "run-gaze", out / "eval"
    t_all = time.perf_counter()

    with pipe.stage("generate", f"generating {cfg.train_episodes} expert demonstrations per task "
                    f"({', '.join(tasks)}) at {cfg.width}x{cfg.height}") as stage:
        generate_demonstrations(stage, data, tasks, cfg.train_episodes, workers=cfg.workers,
                                seed=cfg.seed, height=cfg.height, width=cfg.width, noise=cfg.noise,
                                command=" ".join(["daa", *sys.argv[1:]]), progress=progress,
                                antialias=cfg.antialias)

    runs = {"gaze": gaze_run, "policy": run}
    with pipe.stage("train", f"training the {cfg.recipe} recipe: the gaze predictor ({gaze_run.name}/) "
                    f"and the policy ({run.name}/) at once, as two processes") as stage:
        if all_finished(runs.values()):
            print(f"using the finished training runs in {gaze_run} and {run} (delete them to retrain)")
            trained = {part: json.loads((r / "run.json").read_text()) for part, r in runs.items()}
            stage.reused()
        else:
            model_cfg = config_named(cfg.recipe).override(cfg.overrides)
            policy_cfg = config_named(cfg.recipe, "policy").override(cfg.overrides)
            trained = train_apart(model_cfg, data, runs, {"gaze": cfg.gaze_epochs, "policy": cfg.epochs},
                                  cfg.train_steps, cfg.device, cfg.threads, progress, policy_cfg)
    result = trained["policy"]

    with pipe.stage("eval", f"evaluating the policy and the scripted expert on {cfg.eval_episodes} "
                    "unseen episodes per task", resumes=False):
        agents = [AgentSpec("daa", "daa", str(run), gaze_run=str(gaze_run)), AgentSpec("expert", "expert")]
        plan = plan_evaluation(agents, tasks, cfg.eval_episodes, horizon=cfg.max_steps, data=data,
                               workers=cfg.workers, videos=cfg.videos, device=cfg.device)
        reference = usable_reference(cfg.reference, plan.runner.height, plan.runner.width,
                                     plan.runner.controller_kp)
        if reference is not None:
            agents.insert(1, AgentSpec("reference", "daa", str(reference)))
        meta = {"run": str(run), "gaze predictor": str(gaze_run), "recipe": cfg.recipe,
                "training steps": result.get("steps"), "training epochs": result.get("epochs"),
                "gaze training steps": trained["gaze"].get("steps"),
                "gaze training epochs": trained["gaze"].get("epochs"),
                "training episodes per task": cfg.train_episodes, "mode source": "fovea rule", **plan.meta}
        results = evaluate(agents, plan.specs, plan.runner, ev, meta, progress=progress)

    with pipe.stage("report", "writing the report", resumes=False):
        report = render_report(ev)

    rates = {a.name: rate_of(r for r in results if r.agent == a.name).to_dict() for a in agents}
    timings = {f"{name}_s": s for name, s in pipe.wall_s().items()}
    timings["total_s"] = round(sum(timings.values()), 1)  # the stages' own work, resumes summed
    timings["this_run_s"] = round(time.perf_counter() - t_all, 1)
    doc = {"config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
           "training": {k: result.get(k) for k in ("steps", "epochs", "train_loss", "val_loss",
                                                   "samples_per_s", "stopped")},
           "gaze_training": {k: trained["gaze"].get(k) for k in ("steps", "epochs", "train_loss",
                                                                 "val_loss", "samples_per_s", "stopped")},
           "success": rates, "timings_s": timings, "report": str(report)}
    (out / "demo.json").write_text(json.dumps(doc, indent=1) + "\n")
    print("\n" + headline(results, [a.name for a in agents]).replace("**", ""))
    print(f"report: {report}  (total {timings['total_s'] / 60:.1f} min)")
    return doc


def usable_reference(path: Path | None, height: int, width: int,
                     controller_kp: float | None = None) -> Path | None:
    """`path` if it holds a trained run for images of height x width and arms of stiffness
    `controller_kp` (None: any), else None (and why)."""
    from daa.data.facts import run_facts

    if path is None:
        return None
    if not (Path(path) / "config.json").is_file():
        print(f"no reference policy in {path}: evaluating the fresh policy and the expert only")
        return None
    facts = run_facts(path)
    if facts is not None and facts.size != (height, width):
        print(f"the reference policy in {path} was trained on {facts.size[1]}x{facts.size[0]} images, "
              f"the demo renders {width}x{height}: not evaluated")
        return None
    kp = facts.controller_kp if facts is not None and facts.controller_kp else LEGACY_CONTROLLER_KP
    if controller_kp is not None and kp != controller_kp:
        print(f"the reference policy in {path} was trained on arms of stiffness {kp}, the "
              f"demo simulates {controller_kp}: not evaluated")
        return None
    return Path(path)


def register(subparsers: argparse._SubParsersAction) -> None:
    d = DemoConfig()
    p = subparsers.add_parser(
        "demo", help="the main job: simulate data, train the tiny preset, evaluate, report",
        description="Generate expert demonstrations in the simulator, train the tiny preset, "
        "evaluate it against the scripted expert and write the report (about 20 min on a 2-core CPU).",
    )
    p.add_argument("--out", type=Path, default=d.out, help=f"output folder (default {d.out})")
    add_recipe_arguments(p, d)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes,
                   help=f"evaluation episodes per task (default {d.eval_episodes})")
    p.add_argument("--epochs", type=int, default=d.epochs, help=f"policy training epochs (default {d.epochs})")
    p.add_argument("--gaze-epochs", type=int, default=d.gaze_epochs,
                   help=f"gaze predictor training epochs (default {d.gaze_epochs})")
    p.add_argument("--train-steps", type=int, default=None, help="stop training after N steps")
    add_horizon_argument(p, None, "1.5 x the task's longest demonstration")
    p.add_argument("--videos", type=int, default=d.videos, help=f"videos per agent and task (default {d.videos})")
    p.add_argument("--reference", type=Path, default=d.reference,
                   help="a trained run to evaluate beside the fresh one (default: the shipped reference)")
    p.add_argument("--no-reference", action="store_true", help="do not evaluate a reference policy")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cfg = DemoConfig(
        out=args.out, tasks=tuple(args.tasks or ()), train_episodes=args.train_episodes,
        eval_episodes=args.eval_episodes, height=args.height, width=args.width, recipe=args.config,
        epochs=args.epochs, gaze_epochs=args.gaze_epochs, train_steps=args.train_steps, max_steps=args.horizon,
        workers=args.workers, videos=args.videos, seed=args.seed, noise=args.noise, device=args.device,
        threads=args.threads,
        overrides=list(args.set), reference=None if args.no_reference else args.reference,
    )
    from daa.logs import Done

    doc = run_demo(cfg, progress=not args.no_progress)
    return Done(str(cfg.out), Done.successes(doc["success"]))
