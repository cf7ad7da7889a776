"""The architecture (docs/architecture.md#layers) as the folders under navexp/ draw it: each folder is a layer or a
device family of one layer; a module imports only modules of its own layer or of the layers below; the device
families stay apart; no import circle; the numerical core (the layers up to ``episode``) imports no Hydra,
OmegaConf, MCAP or matplotlib, checked on the source of every module."""
import ast
from pathlib import Path

import pytest

NAVEXP = Path(__file__).resolve().parent.parent / "navexp"
#: the layers, bottom first; one entry per folder (or top-level module) of navexp/. Every folder of navexp/ must be
#: placed here, so a new folder is a decision about where it sits.
LAYERS = (
    ("base",),                                        # registries, statuses, stop requests
    ("sim",),                                         # plant, geometry, world and sensors, grids, shortest path
    ("scenario", "planner", "avoider", "tracker"),    # scenes to run in, and the three device families
    ("config",),                                      # schema, checks, budget, the populated registries
    ("episode",),                                     # one episode: the loop, a period's steps, record, metrics
    ("log",),                                         # the MCAP log
    ("app",),                                         # the run layer: Hydra task, run folder, caches, MLflow
    ("replay",),                                      # figures, animation and re-simulation from a log
    ("run",),                                         # the entry point
)
LAYER_OF = {name: i for i, names in enumerate(LAYERS) for name in names}
#: the device layer's folders import nothing of each other
APART = LAYERS[2]
CORE_LAYERS = range(LAYER_OF["episode"] + 1)
# the numerical core must not import these (the log, app, replay and analysis layers do the I/O)
FORBIDDEN = ("hydra", "hydra_plugins", "omegaconf", "mcap", "mcap_protobuf", "foxglove_schemas_protobuf",
             "matplotlib", "mlflow", "analysis")


def module_name(path: Path) -> str:
    parts = path.relative_to(NAVEXP.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_name(name: str) -> str:
    """``navexp.sim.plant`` -> ``sim``; ``navexp`` itself -> ``""``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


MODULES = sorted(NAVEXP.rglob("*.py"))
CORE = [p for p in MODULES if LAYER_OF.get(layer_name(module_name(p)), 99) in CORE_LAYERS]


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


def test_every_folder_of_navexp_is_a_placed_layer():
    folders = {p.name for p in NAVEXP.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    modules = {p.stem for p in NAVEXP.glob("*.py") if p.stem != "__init__"}
    assert folders | modules == set(LAYER_OF), (folders | modules) ^ set(LAYER_OF)


def test_core_modules_exist():
    names = {module_name(p) for p in CORE}
    assert {"navexp.sim.plant", "navexp.sim.world", "navexp.planner.plan", "navexp.avoider.base",
            "navexp.tracker.kinematics", "navexp.tracker.loops", "navexp.tracker.rbf.net", "navexp.episode.loop",
            "navexp.config.schema"} <= names


@pytest.mark.parametrize("path", CORE, ids=module_name)
def test_numerical_module_imports_no_io_library(path):
    bad = [m for m in imported_modules(path)
           if m.split(".")[0] in FORBIDDEN or LAYER_OF.get(layer_name(m), -1) not in CORE_LAYERS and m.startswith("navexp.")]
    assert not bad, f"{module_name(path)} imports {bad}"


def _graph():
    """module -> the navexp modules it imports (module level and inside functions)."""
    names = {module_name(p) for p in MODULES}
    g = {}
    for p in MODULES:
        deps = set()
        for m in imported_modules(p):
            if m.startswith("navexp"):
                while m not in names and "." in m:  # `from .rbf import _kernels` names the package
                    m = m.rpartition(".")[0]
                deps.add(m)
        g[module_name(p)] = deps - {module_name(p)}
    return g


def test_no_import_climbs_up_a_layer_and_device_families_stay_apart():
    bad = []
    for mod, deps in _graph().items():
        if mod == "navexp":
            continue
        lm = layer_name(mod)
        for d in deps:
            ld = layer_name(d)
            if d == "navexp" or LAYER_OF[ld] > LAYER_OF[lm]:
                bad.append(f"{mod} -> {d} (climbs from {lm} up to {ld or 'navexp'})")
            elif lm != ld and lm in APART and ld in APART:
                bad.append(f"{mod} -> {d} (device families {lm} and {ld} stay apart)")
    assert not bad, bad


def test_no_two_way_tie_between_layers():
    ties = {(layer_name(m), layer_name(d)) for m, deps in _graph().items() for d in deps if m != "navexp"}
    two_way = sorted((a, b) for a, b in ties if a < b and (b, a) in ties)
    assert not two_way, two_way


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
