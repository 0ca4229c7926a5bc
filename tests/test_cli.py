"""The `daa` command as a whole."""


def test_the_command_line_builds_without_importing_torch():
    """`daa --help` and every parser stay fast: torch (a second to import) loads only when a
    command runs that needs it."""
    import subprocess
    import sys

    code = "import sys, daa.cli; daa.cli.build_parser(); print(sorted({'torch', 'robosuite'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
