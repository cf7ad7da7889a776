"""Hostile run folders beside good ones (issue 28 items 1-3): every tool that reads a run folder — aggregate,
report and the sweep's skip-completed check — ends each case within 10 s and 1 GiB, with no traceback,
exit <= 2, marks exactly the hostile run invalid with the reason, and still counts the good runs.

The good runs come from one real two-job sweep (its ``env.name`` holds ``x/../../../ESCAPED``: the jobs must
stay inside the sweep folder). Each hostile case is a copy of a good job with one thing broken.
"""
from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import run_cli

REPO = Path(__file__).resolve().parents[2]
GiB = 2**30
MiB = 2**20

# the measuring wrapper: runs a module as ``python -m`` would and prints its own peak RSS and CPU seconds last on
# stderr. Time is judged by CPU seconds (<= 10 s), not wall time, which the shared machine's load inflates; a
# hang (a FIFO waited on) is caught by the wall-clock timeout of the subprocess (60 s).
WRAP = textwrap.dedent("""
    import atexit, resource, runpy, sys
    def _report():
        u = resource.getrusage(resource.RUSAGE_SELF)
        # VmHWM: this image's own peak since exec (ru_maxrss would keep the peak of pytest, which exec'd it)
        with open("/proc/self/status") as fh:
            hwm = next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:"))
        print(f"MAXRSS_KB {hwm} {u.ru_utime + u.ru_stime:.3f}", file=sys.stderr, flush=True)
    atexit.register(_report)
    mod = sys.argv[1]
    sys.argv = [mod] + sys.argv[2:]
    runpy.run_module(mod, run_name="__main__", alter_sys=True)
""")


def _first_chunk_middle(b: bytes) -> int:
    i = 8
    while i < len(b):
        op, n = b[i], struct.unpack_from("<Q", b, i + 1)[0]
        if op == 0x06:
            return i + 9 + n // 2
        i += 9 + n
    raise AssertionError("no chunk in the log")


def _break(case: str, job: Path) -> None:
    p = job / "summary.json"
    s = json.loads(p.read_text())
    if case == "fifo":
        p.unlink()
        os.mkfifo(p)
    elif case in ("dev-zero", "dev-urandom"):
        p.unlink()
        p.symlink_to("/dev/" + case[4:])
    elif case == "metrics-20k":
        s["metrics"].update({f"m{i}": float(i) for i in range(20_000)})
    elif case == "overrides-100k":
        s["overrides"] += [f"env.k{i}={i}" for i in range(100_000)]
    elif case == "seed-2**70":
        s["seed"] = 2**70
    elif case == "valid-63MiB":
        s["plan"]["big"] = [0.123456789012] * (63 * MiB // 16)
    elif case == "valid-12MiB":
        s["plan"]["big"] = [0.123456789012] * (12 * MiB // 16)
    elif case == "metrics-NaN-strings":
        s["metrics"] = {k: "NaN" for k in s["metrics"]}
    elif case == "no-run.mcap":
        (job / "run.mcap").unlink()
    elif case == "flipped-chunk-byte":
        b = bytearray((job / "run.mcap").read_bytes())
        b[_first_chunk_middle(bytes(b))] ^= 0x40
        (job / "run.mcap").write_bytes(bytes(b))
    else:
        raise AssertionError(case)
    if not p.is_symlink() and p.is_file() and case not in ("no-run.mcap", "flipped-chunk-byte"):
        p.write_text(json.dumps(s))


#: case -> what the invalid row's reason says (None: the run stays valid)
CASES = {
    "fifo": "not a regular file",
    "dev-zero": "not a regular file",
    "dev-urandom": "not a regular file",
    "metrics-20k": "metrics: more than 5000 values",
    "overrides-100k": "overrides: 100",  # "100002 of them, more than 5000"
    "seed-2**70": "outside int64",
    "valid-63MiB": "larger than 16777216 bytes",
    "valid-12MiB": None,  # within the 16 MiB cap: read, and counted
    "metrics-NaN-strings": "is not a number",
    "no-run.mcap": "no run.mcap",
    "flipped-chunk-byte": "CRC mismatch",
}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile_runs") / "a" / "b" / "c"
    root.mkdir(parents=True)
    sw = root / "sweep"
    r = run_cli(["-m", "env=empty", "planner=straight", "env.t_max_s=0.5", "env.name='x/../../../ESCAPED'",
                 "seed=0,1", f"hydra.sweep.dir={sw}", "hydra.launcher.n_jobs=1"], root, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    jobs = sorted(p.parent for p in sw.glob("*/summary.json"))
    assert len(jobs) == 2, list(sw.iterdir())
    for case in CASES:
        dst = sw / f"case_{case.replace('*', 'x')}"
        shutil.copytree(jobs[0], dst, symlinks=True)
        _break(case, dst)
    return root, sw, jobs


def test_the_jobs_stay_inside_the_sweep_folder(sweep):
    """``env.name='x/../../../ESCAPED'`` names one folder per job inside the sweep (it used to write both jobs
    above the sweep folder); ``jobs.json`` lists them."""
    root, sw, jobs = sweep
    assert not list(root.parent.parent.rglob("ESCAPED*")), "a job escaped its sweep folder"
    assert all(j.parent == sw and "x%2F..%2F" in j.name for j in jobs), jobs
    listed = {j["dir"] for j in json.loads((sw / "jobs.json").read_text())["jobs"]}
    assert listed == {j.name for j in jobs}


def _measured(args, cwd, timeout=180):
    """(the CompletedProcess, its stderr lines but the measure, peak RSS in bytes, CPU seconds)."""
    r = subprocess.run([sys.executable, "-c", WRAP, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    m = [ln.split() for ln in lines if ln.startswith("MAXRSS_KB ")]
    assert m, r.stderr[-2000:]
    return r, [ln for ln in lines if not ln.startswith("MAXRSS_KB ")], int(m[-1][1]) * 1024, float(m[-1][2])


def _rows(sw: Path) -> dict:
    from analysis.dataset import read_dataset

    df = read_dataset(sw / "_dataset")
    return {Path(r).name: (bool(v), str(why)) for r, v, why in zip(df["run_dir"], df["valid"], df["reason"])}


def _check_rows(rows: dict, jobs) -> None:
    for j in jobs:
        assert rows[j.name][0], (j.name, rows[j.name])  # the good runs beside the hostile ones still count
    for case, why in CASES.items():
        valid, reason = rows[f"case_{case.replace('*', 'x')}"]
        if why is None:
            assert valid, (case, reason)
        else:
            assert not valid and why in reason, (case, reason)


def test_aggregate_marks_each_hostile_run_invalid_and_counts_the_good_ones(sweep):
    root, sw, jobs = sweep
    r, err, rss, cpu = _measured(["navexp.analysis.aggregate", str(sw), "--quiet"], root)
    assert r.returncode == 0, "\n".join(err)[-3000:]
    assert "Traceback" not in r.stderr and not err, err
    assert cpu < 10 * (len(CASES) + 2) and rss < GiB, (cpu, rss)
    n_bad = sum(why is not None for why in CASES.values())
    assert f"{len(CASES) + 2} runs, {len(CASES) + 2 - n_bad} valid, {n_bad} failed" in r.stdout, r.stdout[:3000]
    fails = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("FAILED ")]
    assert len(fails) == n_bad and all(len(ln) < 1000 for ln in fails), fails  # one line per hostile run
    _check_rows(_rows(sw), jobs)


ALONE_DRIVER = textwrap.dedent("""
    import contextlib, io, json, os, resource, signal, sys
    from analysis.aggregate import main
    import navexp.config.schema  # (imported by the first override check: paid once, before the forks)
    out = {}
    for name, (folder, ds) in json.loads(sys.argv[1]).items():
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # one fresh process per case: its own CPU time and peak RSS
            os.close(r)
            signal.alarm(60)  # a hang ends the case
            so, se = io.StringIO(), io.StringIO()
            try:
                with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
                    rc = main([folder, "--quiet", "--dataset", ds])
            except BaseException as e:
                rc = f"{type(e).__name__}: {e}"
            u = resource.getrusage(resource.RUSAGE_SELF)
            os.write(w, json.dumps({"rc": rc, "stdout": so.getvalue(), "stderr": se.getvalue(),
                                    "cpu": u.ru_utime + u.ru_stime, "rss": u.ru_maxrss * 1024}).encode())
            os._exit(0)
        os.close(w)
        with os.fdopen(r, "rb") as fh:
            data = fh.read()
        os.waitpid(pid, 0)
        out[name] = json.loads(data) if data else {"rc": "no answer (killed)"}
    print(json.dumps(out))
""")


#: the cases that cost time or memory if mishandled (the others are checked together above)
ALONE = ("fifo", "dev-zero", "dev-urandom", "metrics-20k", "overrides-100k", "valid-63MiB", "valid-12MiB")


@pytest.mark.slow
def test_each_hostile_run_alone_is_refused_in_time_and_memory(sweep, tmp_path):
    """Each case alone beside the two good runs, through aggregate in a process of its own (forked from one
    that imported the analysis once): exit 0, nothing on stderr, within 10 s of CPU and 1 GiB (the peak RSS
    includes the ~0.3 GiB of the imported libraries), the good runs counted."""
    root, sw, jobs = sweep
    cases = {}
    for case in ALONE:
        d = tmp_path / case.replace("*", "x")
        d.mkdir()
        for j in jobs + [sw / f"case_{case.replace('*', 'x')}"]:  # hard links: no copy of the big files
            shutil.copytree(j, d / j.name, symlinks=True, copy_function=os.link)
        cases[case] = (str(d), str(tmp_path / f"ds_{case.replace('*', 'x')}"))
    r = subprocess.run([sys.executable, "-c", ALONE_DRIVER, json.dumps(cases)], cwd=REPO, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    bad = {}
    for case in ALONE:
        why, o = CASES[case], res[case]
        want = "3 runs, " + ("3 valid" if why is None else "2 valid")
        if o["rc"] != 0 or o["stderr"].strip() or want not in o["stdout"] or o["cpu"] > 10 or o["rss"] > GiB:
            bad[case] = {k: (v[-500:] if isinstance(v, str) else v) for k, v in o.items()}
    assert not bad, json.dumps(bad, indent=1)


@pytest.mark.slow
def test_report_counts_the_good_runs_and_lists_the_hostile_ones(sweep, tmp_path):
    """The report reads the same folder: exit 0 within 1 GiB, every refused summary listed unreadable with
    its reason, the good runs counted (runs of one config hash count once: the valid one of job 0 and its
    valid 12 MiB copy are one simulation; the copies whose log fails are that simulation too, dropped for it)."""
    root, sw, jobs = sweep
    out = tmp_path / "report"
    r, err, rss, _cpu = _measured(["navexp.analysis.report", str(sw), "--no-logs", "-o", str(out)], root,
                                  timeout=900)
    assert r.returncode == 0, "\n".join(err)[-3000:]
    assert "Traceback" not in r.stderr and rss < GiB, rss
    text = (out / "report.md").read_text()
    assert " runs, 2 valid " in text, text[:600]
    for case in ("fifo", "dev-zero", "dev-urandom", "metrics-20k", "overrides-100k", "seed-2**70", "valid-63MiB",
                 "metrics-NaN-strings"):
        line = next((ln for ln in text.splitlines() if f"case_{case.replace('*', 'x')}`" in ln), "")
        assert "**unreadable**" in line and CASES[case] in line, (case, line)


SKIP_DRIVER = textwrap.dedent("""
    import json, signal, sys, time
    from pathlib import Path
    from navexp.app.task import completed_summary
    chash, out = sys.argv[1], {}
    for d in sys.argv[2:]:
        signal.alarm(60)  # a hang (a FIFO waited on) ends the driver
        t = time.process_time()
        out[Path(d).name] = [completed_summary(Path(d), chash) is not None, time.process_time() - t]
        signal.alarm(0)
    with open("/proc/self/status") as fh:  # this image's own peak since exec (not pytest's, as ru_maxrss)
        out["_rss"] = next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:")) * 1024
    print(json.dumps(out))
""")


def test_skip_completed_reruns_every_hostile_run_and_skips_the_good_ones(sweep):
    """The sweep's skip-completed check (``navexp.app.task.completed_summary``, what a rerun calls for each job):
    a hostile folder is redone, a good one skipped."""
    root, sw, jobs = sweep
    chash = json.loads((jobs[0] / "summary.json").read_text())["config_hash"]
    dirs = [str(jobs[0])] + [str(sw / f"case_{c.replace('*', 'x')}") for c in CASES]
    r = subprocess.run([sys.executable, "-c", SKIP_DRIVER, chash, *dirs], cwd=root, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out.pop("_rss") < GiB
    assert out[jobs[0].name][0] is True
    for case, why in CASES.items():
        skipped, took = out[f"case_{case.replace('*', 'x')}"]
        assert skipped is (why is None), (case, skipped)
        assert took < 10, (case, took)
