"""The numerical core imports no Hydra, OmegaConf, MCAP or matplotlib (the run, log, replay and analysis
layers do the I/O), checked on the source of every module."""
import ast
from pathlib import Path

import pytest

NAVEXP = Path(__file__).resolve().parent.parent / "navexp"
IO_LAYER = {"app", "run", "log", "mcapw", "mcap_read", "replay", "salvage", "launcher", "sweeper"}
FORBIDDEN = ("hydra", "hydra_plugins", "omegaconf", "mcap", "mcap_protobuf", "foxglove_schemas_protobuf",
             "matplotlib")
CORE = sorted(p for p in NAVEXP.glob("*.py") if p.stem not in IO_LAYER and p.stem != "__init__")


def imported_modules(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.ImportFrom) and node.level > 0 and node.module:
            yield f"navexp.{node.module}"


def test_core_modules_exist():
    names = {p.stem for p in CORE}
    assert {"plant", "world", "planner", "avoider", "tracker", "adaptive", "rbf", "episode", "config"} <= names


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.stem)
def test_numerical_module_imports_no_io_library(path):
    bad = [m for m in imported_modules(path) if m.split(".")[0] in FORBIDDEN
           or (m.startswith("navexp.") and m.split(".")[1] in IO_LAYER)]
    assert not bad, f"{path.name} imports {bad}"
