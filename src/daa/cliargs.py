"""Command-line pieces that several subcommands share (config choice and its overrides),
so that one command's parser never imports another's."""

from __future__ import annotations

import argparse

from daa.config import ABLATIONS


def add_ablation_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ablation", choices=tuple(ABLATIONS), default=None,
                        help="the paper's ablation on top of --config: " + "; ".join(
                            f"{k} = {' '.join(v)}" for k, v in ABLATIONS.items()))


def overrides(args: argparse.Namespace) -> list[str]:
    """The ablation's overrides, then `--set`'s (which win)."""
    return [*ABLATIONS.get(args.ablation or "", ()), *args.set]


def is_loopback(host: str) -> bool:
    """Whether `--host` serves this machine only (a server on any other interface says so)."""
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False

