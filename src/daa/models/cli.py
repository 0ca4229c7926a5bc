"""`daa model summary --config tiny|small|paper|FILE.json [--ablation NAME]`: parameter counts per part.
`daa model weights lite0 --out FILE`: ImageNet backbone weights for `backbone.pretrained_path`."""

from __future__ import annotations

import argparse

from daa.config import preset_or_file
from daa.train.cli import add_ablation_argument, overrides


def register(subparsers: argparse._SubParsersAction) -> None:
    model = subparsers.add_parser("model", help="inspect the DAA networks")
    commands = model.add_subparsers(dest="model_command", metavar="COMMAND")
    summary = commands.add_parser("summary", help="parameter counts per part (meta device)")
    summary.add_argument("--config", default="paper", help="preset (tiny, small, paper) or JSON file")
    summary.add_argument(
        "--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="override a field"
    )
    add_ablation_argument(summary)
    summary.set_defaults(func=run_summary)
    weights = commands.add_parser(
        "weights", help="write ImageNet backbone weights (from an installed package) as safetensors")
    weights.add_argument("name", choices=("lite0",), help="lite0: EfficientNet-Lite0 (timm efficientnet_lite0)")
    weights.add_argument("--out", required=True, help="safetensors file to write")
    weights.set_defaults(func=run_weights)
    model.set_defaults(func=lambda args: (model.print_help(), 2)[1])


def run_summary(args: argparse.Namespace) -> int:
    from daa.models.summary import paper_comparable, parameter_counts

    cfg = preset_or_file(args.config).override(overrides(args))
    counts = parameter_counts(cfg)
    width = max(len(k) for k in counts)
    print(f"config {args.config}: parameters per part")
    for name, n in counts.items():
        if name == "total":
            print("-" * (width + 16))
        print(f"  {name:<{width}} {n:>12,d}  ({n / 1e6:7.2f}M)")
    n = paper_comparable(counts)
    print(f"  {'policy + language':<{width}} {n:>12,d}  ({n / 1e6:7.2f}M; counted as the paper counts its 350M model)")
    return 0


def run_weights(args: argparse.Namespace) -> int:
    from daa.models.weights import LITE0_TIMM_NAME, lite0_timm_weights

    out = lite0_timm_weights(args.out)
    print(f"wrote {out}: {LITE0_TIMM_NAME} ImageNet weights; train with --set "
          f"policy.backbone.name={LITE0_TIMM_NAME} --set policy.backbone.channels=1 "
          f"--set policy.backbone.depth=1 --set policy.backbone.pretrained_path={out}")
    return 0
