"""The package follows the flow of data (docs/architecture.md): every module imports only
its own room, the rooms upstream of it and the ground floor, never one downstream, not
even inside a function."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "daa"
ROOMS = {"data": 1, "sim": 2, "teleop": 3, "models": 3, "train": 4, "annotate": 5, "eval": 6,
         "deploy": 7, "bench": 8}
"""Each room's floor: a room imports rooms of lower floors (teleop and models, both on the
floor above sim, import neither the other)."""
TOP = {"cli", "demo", "reference", "experiment", "peers", "pipeline"}
"""The top floor's modules: commands composed of every room (`peers` is `experiment`'s) and
the stages they are composed of (`pipeline`)."""
COMMANDS = {"demo", "reference", "experiment"}


def _place(module: str) -> tuple[int, str]:
    room = module.split(".")[1]
    if room in ROOMS:
        return ROOMS[room], room
    return (9, room) if room in TOP else (0, room)


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("daa."):
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("daa."))


def test_no_module_imports_from_a_floor_above_its_own():
    upward = []
    for path in SRC.rglob("*.py"):
        module = ".".join(path.relative_to(SRC.parent).with_suffix("").parts).removesuffix(".__init__")
        if module == "daa":
            continue
        floor, room = _place(module)
        for target in _imports(path):
            t_floor, t_room = _place(target)
            if t_floor > floor or (t_floor == floor and t_room != room and floor not in (0, 9)):
                upward.append(f"{module} imports {target}")
    assert upward == []


def test_the_top_floors_commands_do_not_import_each_other():
    """`daa reference`, `daa demo` and `daa experiment` share their stages through
    `daa.pipeline` and their recipe arguments through `daa.cliargs`."""
    crossing = [f"daa.{name} imports {t}" for name in COMMANDS
                for t in _imports(SRC / f"{name}.py") if t.split(".")[1] in COMMANDS - {name}]
    assert crossing == []
