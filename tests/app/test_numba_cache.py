"""numba's cache in the user cache folder (docs/architecture.md#arch-numba-cache): ``NUMBA_CACHE_DIR`` set by
``import navexp`` unless the user set it, two workers compiling into an empty cache at once both finish with the
same numbers (and a third loads their kernels), and the first run on a machine says in one line that it
compiles."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba

import navexp
import navexp.app.execute as execute_mod
import navexp.app.net_cache as net_cache

from conftest import wait_for

SHOW = "import {first}, navexp, numba, os; print(os.environ['NUMBA_CACHE_DIR'], numba.config.CACHE_DIR)"


def _show(env, first="sys"):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | env
    r = subprocess.run([sys.executable, "-c", SHOW.format(first=first)], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_numba_cache_in_the_user_cache_folder_unless_set(tmp_path):
    from navexp.base.cachedir import kernel_sources_digest

    want = str(tmp_path / "xdg" / "navexp" / "numba" / kernel_sources_digest())
    assert _show({"XDG_CACHE_HOME": str(tmp_path / "xdg")}) == [want, want]
    assert _show({"XDG_CACHE_HOME": str(tmp_path / "xdg")}, first="numba") == [want, want]  # numba imported first
    mine = str(tmp_path / "mine")
    assert _show({"XDG_CACHE_HOME": str(tmp_path / "xdg"), "NUMBA_CACHE_DIR": mine}) == [mine, mine]


def _copy_kernel_sources(dst: Path) -> Path:
    import shutil

    from navexp.base.cachedir import KERNEL_PACKAGES

    src = Path(navexp.__file__).resolve().parent
    for pkg in KERNEL_PACKAGES + ("app",):
        shutil.copytree(src / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_the_cache_folder_changes_with_any_kernel_source_not_with_the_run_layer(tmp_path):
    """numba keys a cached function by its own file only: the compiled period calls the plant's kernel from
    another file, so an update of plant_kernel.py alone must land in another cache folder (else the period
    would keep the old plant's machine code)."""
    from navexp.base.cachedir import kernel_sources_digest

    root = _copy_kernel_sources(tmp_path / "navexp")
    d0 = kernel_sources_digest(root)
    assert d0 == kernel_sources_digest(Path(navexp.__file__).resolve().parent)  # contents, not where they are
    plant = root / "sim" / "plant_kernel.py"
    plant.write_text(plant.read_text() + "\n# an edit\n")
    d1 = kernel_sources_digest(root)
    assert d1 != d0
    app = root / "app" / "execute.py"  # the run layer holds no kernel
    app.write_text(app.read_text() + "\n# an edit\n")
    assert kernel_sources_digest(root) == d1
    (root / "tracker" / "rbf" / "new_kernel.py").write_text("x = 1\n")  # a new module counts too
    assert kernel_sources_digest(root) not in (d0, d1)


def test_unused_cache_versions_are_pruned_the_current_and_recent_kept(tmp_path):
    from navexp.base.cachedir import PRUNE_AFTER_DAYS, _prune

    parent = tmp_path / "numba"
    old, recent, keep, other = (parent / n for n in ("0" * 16, "1" * 16, "2" * 16, "not-a-digest"))
    for d in (old, recent, keep, other):
        d.mkdir(parents=True)
        (d / "x.nbi").write_text("")
    long_ago = os.path.getmtime(recent) - (PRUNE_AFTER_DAYS + 1) * 86400
    for d in (old, keep, other):
        os.utime(d, (long_ago, long_ago))
    _prune(parent, keep)
    assert not old.exists() and recent.exists() and keep.exists() and other.exists()


WORKER = r"""
import sys, time
from pathlib import Path
import numpy as np
from navexp.planner.flow import _flow, relax_path
from navexp.planner.params import PlannerParams
from navexp.planner.penalty import PenaltyNet
rng = np.random.default_rng(3)
net = PenaltyNet(rng.normal(size=(6, 2)), rng.normal(size=6), rng.normal(size=6), 0.1, np.zeros(2), np.ones(2) * 2)
Path(sys.argv[1]).touch()
while not Path(sys.argv[2]).exists():  # start together
    time.sleep(0.01)
P, it, move = relax_path(PlannerParams(max_iterations=50, n_via=5), net, [0.0, 0.0], [2.0, 2.0],
                         np.linspace([0.3, 0.3], [1.7, 1.7], 5), (0, 2, 0, 2), 0.0, 2)
print(P.tobytes().hex(), it, sum(_flow.stats.cache_hits.values()), sum(_flow.stats.cache_misses.values()))
"""


def test_two_workers_compiling_into_an_empty_cache_at_once(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    go = tmp_path / "go"

    def start(i):
        return subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path / f"ready{i}"), str(go)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    procs = [start(i) for i in range(2)]
    wait_for(lambda: all((tmp_path / f"ready{i}").exists() for i in range(2))
             or any(p.poll() is not None for p in procs), 120, "both workers ready")
    go.touch()
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    lines = [o[0].split() for o in outs]
    assert lines[0][:2] == lines[1][:2]  # the same path
    assert lines[0][3] == "1" or lines[1][3] == "1"  # compiled (both, unless one wrote before the other looked)
    assert list((tmp_path / "numba").rglob("flow._flow-*.nbi"))  # into the folder asked for
    third = start(2)
    go.touch()
    out, err = third.communicate(timeout=300)
    assert third.returncode == 0, err
    assert out.split()[:2] == lines[0][:2] and out.split()[2:] == ["1", "0"]  # loaded, not compiled


def test_the_first_run_says_it_compiles_once(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    stamp = execute_mod._first_compile_notice()
    err = capsys.readouterr().err
    assert stamp is not None and len(err.splitlines()) == 1
    assert "compiling navexp's kernels once for this machine (~" in err
    stamp.touch()  # what a finished run does
    assert execute_mod._first_compile_notice() is None and capsys.readouterr().err == ""
    monkeypatch.setattr(numba.config, "DISABLE_JIT", True)  # nothing is compiled: nothing to say
    assert net_cache.kernels_stamp() is None
    monkeypatch.undo()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "other"))  # another machine's (empty) cache
    assert Path(execute_mod._first_compile_notice()).parent == tmp_path / "other"
