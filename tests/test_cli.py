"""The `daa` command as a whole."""


def test_the_command_line_builds_without_importing_torch():
    """`daa --help` and every parser stay fast: torch (a second to import) loads only when a
    command runs that needs it."""
    import subprocess
    import sys

    code = "import sys, daa.cli; daa.cli.build_parser(); print(sorted({'torch', 'robosuite'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _leaf_parsers(parser, path=()):
    """(command path, parser) of every subcommand that runs something."""
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield " ".join(path), parser
    for sub in subs:
        for name, child in sub.choices.items():
            yield from _leaf_parsers(child, (*path, name))


def test_every_option_of_every_command_says_what_it_is():
    import argparse

    from daa.cli import build_parser

    silent = [f"daa {cmd} {a.option_strings[0]}" for cmd, p in _leaf_parsers(build_parser())
              for a in p._actions if a.option_strings and not a.help and not isinstance(a, argparse._HelpAction)]
    assert silent == []


def test_every_command_shows_examples():
    from daa.cli import build_parser

    missing = [cmd for cmd, p in _leaf_parsers(build_parser()) if "examples:" not in (p.epilog or "")]
    assert missing == []


import pytest  # noqa: E402


@pytest.mark.parametrize("argv, new", [
    (["eval", "--agent", "expert", "--out", "x", "--max-steps", "5"], "--horizon"),
    (["eval", "--run", "models/reference", "--out", "x"], "--agent daa=RUN"),
    (["eval", "--agent", "expert", "--out", "x", "--fixation", "0"], "--controller fixation_frac"),
    (["eval", "--agent", "expert", "--out", "x", "--variations", "lighting"], "--experiments"),
    (["train", "all", "--data", "d", "--out", "r", "--max-steps", "5"], "--train-steps"),
    (["train", "all", "--data", "d", "--out", "r", "--task-groups", "grasp"], "--tasks"),
    (["demo", "--preset", "small"], "--config"),
    (["robot", "--config", "rig.json", "--server", "ws://x", "--instruction", "i"], "--rig"),
])
def test_an_old_spelling_is_one_line_naming_the_new_one(argv, new, capsys, tmp_path, monkeypatch):
    from daa.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"is now {new}" in err[0], err
    assert not any(tmp_path.iterdir())  # nothing ran


def test_every_example_parses():
    import shlex

    from daa.cli import EXAMPLES, build_parser

    parser = build_parser()
    for lines in EXAMPLES.values():
        for line in lines:
            words = shlex.split(line)
            argv = words[words.index("daa.cli") + 1:] if "daa.cli" in words else words[1:]
            try:
                parser.parse_args(argv)
            except SystemExit:
                raise AssertionError(f"the example does not parse: {line}") from None


def test_every_option_with_a_default_shows_it():
    import argparse

    from daa.cli import build_parser

    flags = (argparse._HelpAction, argparse._StoreTrueAction, argparse._StoreFalseAction,
             argparse._VersionAction, argparse._StoreConstAction)
    unshown = [f"daa {cmd} {a.option_strings[0]}" for cmd, p in _leaf_parsers(build_parser())
               for a in p._actions if a.option_strings and not isinstance(a, flags)
               and a.default not in (None, False, argparse.SUPPRESS, [], ()) and "default" not in (a.help or "")]
    assert unshown == []


def test_daa_eval_asks_for_at_most_sixteen_options():
    """Who acts is one structured option (`--agent KIND:NAME=...`), the controller another
    (`--controller KEY=VALUE`), and what a run learned from it carries itself (help included)."""
    import argparse

    from daa.cli import build_parser

    (parser,) = [p for cmd, p in _leaf_parsers(build_parser()) if cmd == "eval"]
    assert sum(1 for a in parser._actions if a.option_strings and a.help != argparse.SUPPRESS) <= 16
