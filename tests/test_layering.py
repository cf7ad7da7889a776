"""The numerical core imports no Hydra, OmegaConf, MCAP or matplotlib (the run, log, replay and analysis
layers do the I/O), checked on the source of every module."""
import ast
from pathlib import Path

import pytest

NAVEXP = Path(__file__).resolve().parent.parent / "navexp"
# the I/O layer: dotted module names under navexp (a package name covers its modules)
IO_LAYER = {"app", "run", "paths", "log", "replay", "launcher", "sweeper"}
FORBIDDEN = ("hydra", "hydra_plugins", "omegaconf", "mcap", "mcap_protobuf", "foxglove_schemas_protobuf",
             "matplotlib")


def module_name(path: Path) -> str:
    parts = path.relative_to(NAVEXP.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def in_io_layer(name: str) -> bool:
    parts = name.split(".")
    return parts[0] == "navexp" and len(parts) > 1 and parts[1] in IO_LAYER


MODULES = sorted(NAVEXP.rglob("*.py"))
CORE = [p for p in MODULES if not in_io_layer(module_name(p)) and module_name(p) != "navexp"]


def imported_modules(path: Path):
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
            yield ".".join(base + ([node.module] if node.module else []))


def test_core_modules_exist():
    names = {module_name(p) for p in CORE}
    assert {"navexp.plant", "navexp.world", "navexp.planner.plan", "navexp.avoider", "navexp.tracker.kinematics",
            "navexp.tracker.loops", "navexp.rbf.net", "navexp.episode", "navexp.config"} <= names


@pytest.mark.parametrize("path", CORE, ids=module_name)
def test_numerical_module_imports_no_io_library(path):
    bad = [m for m in imported_modules(path) if m.split(".")[0] in FORBIDDEN or in_io_layer(m)]
    assert not bad, f"{module_name(path)} imports {bad}"
