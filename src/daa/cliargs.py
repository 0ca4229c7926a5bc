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



class _Renamed(argparse.Action):
    """An old spelling of an option: using it is one error line naming the new one."""

    def __init__(self, option_strings, dest, new: str = "", meaning: str = "", **kwargs):
        kwargs.update(nargs="*", help=argparse.SUPPRESS, default=argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new, self.meaning = new, meaning

    def __call__(self, parser, namespace, values, option_string=None):
        from daa.errors import ConfigError

        raise ConfigError(f"{parser.prog}: {option_string} is now {self.new} ({self.meaning})")


def renamed(parser: argparse.ArgumentParser, old: str, new: str, meaning: str) -> None:
    """Answer `old` (a spelling this command took before) with a line naming `new`."""
    parser.add_argument(old, action=_Renamed, new=new, meaning=meaning, dest=f"_renamed_{old.strip('-')}")


def add_horizon_argument(parser: argparse.ArgumentParser, default: int | None, default_text: str) -> None:
    """`--horizon`: control steps before an episode ends, the same word in every command."""
    parser.add_argument("--horizon", type=int, default=default, metavar="STEPS",
                        help=f"control steps (10 Hz) before an episode ends (default {default_text})")
    renamed(parser, "--max-steps", "--horizon", "control steps per episode; training steps are --train-steps")
