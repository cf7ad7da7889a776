"""The numerical core imports no Hydra, OmegaConf, MCAP or matplotlib (the run, log, replay and analysis
layers do the I/O), checked on the source of every module."""
import ast
from pathlib import Path

import pytest

NAVEXP = Path(__file__).resolve().parent.parent / "navexp"
# the I/O layer: dotted module names under navexp (a package name covers its modules)
IO_LAYER = {"app", "run", "paths", "cache", "log", "replay", "plots", "jobdir", "tracking", "runfolder", "console",
            "yamldump"}  # launcher, sweeper: hydra_plugins/navexp_*
FORBIDDEN = ("hydra", "hydra_plugins", "omegaconf", "mcap", "mcap_protobuf", "foxglove_schemas_protobuf",
             "matplotlib", "mlflow")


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


# ----------------------------------------------------------------------------
# the README's "Architecture": what may import what
# ----------------------------------------------------------------------------
def _graph():
    """module -> the navexp modules it imports (module level and inside functions)."""
    names = {module_name(p) for p in MODULES}
    g = {}
    for p in MODULES:
        deps = set()
        for m in imported_modules(p):
            if m.startswith("navexp"):
                while m not in names and "." in m:  # `from ..rbf import _kernels` names the package
                    m = m.rpartition(".")[0]
                deps.add(m)
        g[module_name(p)] = deps - {module_name(p)}
    return g


DEVICES = ("navexp.planner", "navexp.avoider", "navexp.tracker", "navexp.rbf", "navexp.plant")
ABOVE_DEVICES = ("navexp.episode", "navexp.config", "navexp.variants")
#: device family -> the families it must not import
APART = {
    "navexp.planner": ("navexp.avoider", "navexp.tracker", "navexp.rbf", "navexp.plant"),
    "navexp.avoider": ("navexp.planner", "navexp.tracker", "navexp.rbf", "navexp.plant"),
    "navexp.tracker": ("navexp.planner", "navexp.avoider"),
    "navexp.rbf": ("navexp.planner", "navexp.avoider", "navexp.tracker", "navexp.plant"),
    "navexp.plant": ("navexp.planner", "navexp.avoider", "navexp.tracker", "navexp.rbf", "navexp.world"),
}


def _in(mod, family):
    return mod == family or mod.startswith(family + ".") or (family == "navexp.plant" and mod == "navexp.plant_matrix")


def test_device_families_stay_apart_and_below_episode_config_variants():
    bad = []
    for mod, deps in _graph().items():
        for fam, forbidden in APART.items():
            if _in(mod, fam):
                bad += [f"{mod} -> {d}" for d in deps if any(_in(d, f) for f in forbidden + ABOVE_DEVICES)]
    assert not bad, bad


def test_no_import_circle():
    g = _graph()
    seen, stack, on, low, idx, circles = {}, [], set(), {}, [0], []

    def visit(v):  # Tarjan's strongly connected components
        seen[v] = low[v] = idx[0]
        idx[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in seen:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], seen[w])
        if low[v] == seen[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(g):
        if v not in seen:
            visit(v)
    assert not circles, circles


def test_navexp_never_imports_analysis():
    bad = [f"{m} -> {d}" for m, deps in _graph().items() for d in deps if d.split(".")[1:2] == ["analysis"]]
    bad += [f"{module_name(p)} imports {m}" for p in MODULES for m in imported_modules(p)
            if m.split(".")[0] == "analysis"]
    assert not bad, bad
