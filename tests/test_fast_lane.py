"""The fast lane (``python -m pytest -m "not slow"``) reaches every module of navexp/ and analysis/.

Read from the source, not from a run of the lane: a module is reached when a test file holding at least one test
not marked slow imports it, or imports a module that imports it (the import graph of the package, module-level
imports and imports inside functions, a package's ``__init__`` with each of its modules). A test marked slow, or a
file or class whose ``pytestmark`` is slow, reaches nothing by its own imports. A subprocess counts as an import:
``[..., "-m", "navexp.replay", ...]`` imports ``navexp.replay`` and its ``__main__``, and a string of Python code
(``python -c "import navexp.app.mlflow_mirror"``) its imports. The helpers of tests/ (conftest.py, testkit.py) are
modules of the graph like the package's own.
"""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
TESTS = REPO / "tests"
#: source folder -> the package name it is installed as (pyproject.toml's package-dir: analysis/ is navexp.analysis)
PACKAGES = {REPO / "navexp": "navexp", REPO / "analysis": "navexp.analysis"}
ALIASES = {"analysis": "navexp.analysis"}  # the tests import analysis/ by its folder name as well


def _module_name(path: Path, root: Path, package: str) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join((package, *parts))


def package_modules() -> dict:
    """module name -> source file, for every module of navexp/ and analysis/."""
    return {_module_name(p, root, pkg): p for root, pkg in PACKAGES.items() for p in sorted(root.rglob("*.py"))}


def _canonical(name: str) -> str:
    head, _, rest = name.partition(".")
    return ALIASES[head] + ("." + rest if rest else "") if head in ALIASES else name


def _code_in(node) -> ast.AST | None:
    """The string constant ``node`` parsed as Python, if it is code that imports something."""
    if not (isinstance(node, ast.Constant) and isinstance(node.value, str) and "import " in node.value):
        return None
    try:
        tree = ast.parse(node.value)
    except SyntaxError:
        return None
    return tree if any(isinstance(n, (ast.Import, ast.ImportFrom)) for n in ast.walk(tree)) else None


def _imports_in(nodes, package: str):
    """Dotted names imported anywhere in ``nodes`` (``from a import b`` yields ``a`` and ``a.b``), the modules
    started as ``-m <module>`` in a literal argument list (with ``<module>.__main__``), and the imports of code
    in a string constant (not a docstring)."""
    for tree in nodes:
        docstrings = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr)}
        for node in ast.walk(tree):
            code = None if id(node) in docstrings else _code_in(node)
            if code is not None:
                yield from _imports_in([code], package)
            elif isinstance(node, ast.Import):
                yield from (a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                yield base
                yield from (f"{base}.{a.name}" for a in node.names)
            elif isinstance(node, (ast.List, ast.Tuple)):
                items = [e.value if isinstance(e, ast.Constant) else None for e in node.elts]
                for flag, m in zip(items, items[1:]):
                    if flag == "-m" and isinstance(m, str):
                        yield from (m, m + ".__main__")


def _resolve(names, known) -> set:
    """The known modules among ``names`` (a name below a module, e.g. ``a.b.func``, resolves to ``a.b``)."""
    out = set()
    for name in map(_canonical, names):
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name:
            out.add(name)
    return out


def _is_slow_mark(expr) -> bool:
    """``pytest.mark.slow`` (also called, or one of a list of marks)."""
    if isinstance(expr, (ast.List, ast.Tuple)):
        return any(map(_is_slow_mark, expr.elts))
    if isinstance(expr, ast.Call):
        expr = expr.func
    return isinstance(expr, ast.Attribute) and expr.attr == "slow" and ast.unparse(expr.value).endswith("mark")


def _marked_slow(body) -> bool:
    """A ``pytestmark = ...slow...`` assignment among the statements ``body``."""
    return any(isinstance(s, ast.Assign) and any(getattr(t, "id", None) == "pytestmark" for t in s.targets)
               and _is_slow_mark(s.value) for s in body)


def fast_lane_imports(source: str, package: str = "tests") -> list | None:
    """What a test file contributes to the fast lane: the names it imports outside the tests marked slow, or
    None when it holds no test that runs there."""
    tree = ast.parse(source)
    if _marked_slow(tree.body):
        return None
    kept, fast_tests = [], 0

    def visit(stmts, slow_scope):
        nonlocal fast_tests
        for s in stmts:
            if isinstance(s, ast.ClassDef):
                visit(s.body, slow_scope or _marked_slow(s.body) or any(map(_is_slow_mark, s.decorator_list)))
            elif isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef)) and s.name.startswith("test"):
                if slow_scope or any(map(_is_slow_mark, s.decorator_list)):
                    continue
                fast_tests += 1
                kept.append(s)
            else:
                kept.append(s)  # module-level statements, fixtures and helpers run for the fast tests too

    visit(tree.body, False)
    return list(_imports_in(kept, package)) if fast_tests else None


def import_graph(modules: dict, helpers: dict) -> dict:
    """module -> the modules it imports (its package ``__init__`` included), over the package and the helpers."""
    known = set(modules) | set(helpers)
    graph = {}
    for name, path in {**modules, **helpers}.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = _resolve(_imports_in([ast.parse(path.read_text())], package), known)
        if "." in name:
            deps.add(name.rpartition(".")[0])
        graph[name] = deps - {name}
    return graph


def reached(roots, graph) -> set:
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return seen


def test_every_module_is_reached_by_the_fast_lane():
    modules = package_modules()
    helpers = {p.stem: p for p in TESTS.glob("*.py") if not p.name.startswith("test_")}  # conftest, testkit
    graph = import_graph(modules, helpers)
    roots, fast_files = {"conftest"}, 0  # pytest loads conftest.py for every test
    for f in sorted(set(TESTS.rglob("test_*.py")) - {Path(__file__).resolve()}):  # (its samples below are no tests)
        names = fast_lane_imports(f.read_text())
        if names is not None:
            fast_files += 1
            roots |= _resolve(names, set(modules) | set(helpers))
    assert fast_files > 10
    missing = sorted(set(modules) - reached(roots, graph))
    assert not missing, f"no test outside the slow mark imports (even indirectly) {missing}"


SLOW_FILE = """
import pytest
import navexp.sim.plant
pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore")]
def test_a():
    import navexp.avoider.nets
"""
MIXED_FILE = """
import pytest
from navexp.app import task
def helper():
    from navexp.log import sink
@pytest.mark.slow
def test_long():
    import navexp.planner.plan
@pytest.mark.parametrize("x", [1])
def test_short(x):
    '''import navexp.tracker.loops'''
    subprocess.run([sys.executable, "-m", "navexp.run"])
    subprocess.run([sys.executable, "-c", "import navexp.sim.world; print(1)"])
class TestMore:
    pytestmark = pytest.mark.slow
    def test_c(self):
        import navexp.replay.plots
"""
ONLY_SLOW_FILE = """
import pytest
import navexp.sim.plant
@pytest.mark.slow
def test_long():
    pass
"""


@pytest.mark.parametrize("source, expected", [
    (SLOW_FILE, None),
    (ONLY_SLOW_FILE, None),
    (MIXED_FILE, {"pytest", "navexp.app", "navexp.app.task", "navexp.log", "navexp.log.sink", "navexp.run",
                  "navexp.run.__main__", "navexp.sim.world"}),
], ids=["file-marked-slow", "every-test-slow", "mixed"])
def test_the_reader_drops_what_is_marked_slow(source, expected):
    got = fast_lane_imports(source)
    assert (None if got is None else set(got)) == expected
