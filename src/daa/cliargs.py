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


def add_recipe_arguments(p: argparse.ArgumentParser, d) -> None:
    """The data-and-training flags `daa demo` and `daa reference` share; `d` is the
    command's config with its defaults (a DemoConfig or a ReferenceConfig)."""
    p.add_argument("--tasks", nargs="+", default=None, help="simulator tasks (default: the six base groups)")
    p.add_argument("--train-episodes", type=int, default=d.train_episodes,
                   help=f"demonstrations per task (default {d.train_episodes})")
    p.add_argument("--config", default=d.recipe,
                   help=f"recipe, preset or config JSON file, as daa train takes it (default {d.recipe})")
    renamed(p, "--preset", "--config", "the recipe or preset, named as daa train names it")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override a config field of the recipe (repeatable)")
    p.add_argument("--height", type=int, default=d.height, help=f"image height (default {d.height})")
    p.add_argument("--width", type=int, default=d.width, help=f"image width (default {d.width})")
    p.add_argument("--workers", type=int, default=d.workers, help=f"worker processes (default {d.workers})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"data generation seed (default {d.seed})")
    p.add_argument("--noise", type=float, default=d.noise, metavar="METRES",
                   help=f"DART-style command noise while the expert records (default {d.noise})")
    p.add_argument("--device", default=d.device, help="torch device (default cpu)")
    p.add_argument("--threads", type=int, default=d.threads,
                   help=f"torch CPU threads for training (default {d.threads}; 0 = torch's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
