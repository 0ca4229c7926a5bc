"""`daa model summary --config tiny|small|paper|FILE.json [--ablation NAME]`: parameter counts per part."""

from __future__ import annotations

import argparse

from daa.cliargs import add_ablation_argument, overrides
from daa.config import config_named


def register(subparsers: argparse._SubParsersAction) -> None:
    model = subparsers.add_parser("model", help="inspect the DAA networks")
    commands = model.add_subparsers(dest="model_command", metavar="COMMAND")
    summary = commands.add_parser("summary", help="parameter counts per part (meta device)")
    summary.add_argument("--config", default="paper", help="preset (tiny, small, paper), recipe (reference, demo) or JSON file (default paper)")
    summary.add_argument(
        "--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field"
    )
    add_ablation_argument(summary)
    summary.set_defaults(func=run_summary)
    model.set_defaults(func=lambda args: (model.print_help(), 2)[1])


def run_summary(args: argparse.Namespace) -> int:
    from daa.models.summary import paper_comparable, parameter_counts

    cfg = config_named(args.config).override(overrides(args))
    counts = parameter_counts(cfg)
    frozen = {f"{part}.backbone" for part in ("gaze", "policy")
              if getattr(cfg, part).backbone.frozen and not (part == "policy" and cfg.policy.arch == "rt1")}
    names = {k: f"{k} (frozen)" if k in frozen else k for k in counts}
    width = max(len(k) for k in names.values())
    print(f"config {args.config}: parameters per part")
    for name, n in counts.items():
        if name == "total":
            print("-" * (width + 16))
        print(f"  {names[name]:<{width}} {n:>12,d}  ({n / 1e6:7.2f}M)")
    n = paper_comparable(counts)
    print(f"  {'policy + language':<{width}} {n:>12,d}  ({n / 1e6:7.2f}M; counted as the paper counts its 350M model)")
    return 0
