"""Signal and kill trials against ``python -m navexp.run`` (issue 28 item 4): tried / held / broke.

    python benchmarks/attack_signals.py OUT [all|sweep|single|late] [--src=TREE]

- sweeps (``navexp_local``, 2 workers, long runs): SIGKILL, SIGUSR2, SIGHUP, SIGTERM to the main process once
  both jobs run; held: exit 128 + signal (-9 for SIGKILL), every started run ``interrupted``, no process of the
  group left 10 s later;
- single runs (``env=empty planner=straight``, long): SIGINT, SIGTERM, SIGUSR2, SIGHUP at 0.05, 0.3, 0.8, 1.5,
  2.5, 4 s after the start (start-up on a loaded machine; the episode on an idle one); held: exit 128 + signal,
  the summary (if any) ``interrupted`` with ``finished: false``, no process left.

``late``: single runs of 24,000 steps signalled at 6, 10, 15 s (the episode, on a loaded machine).

``--src TREE`` puts another checkout's navexp first on PYTHONPATH (e.g. ``git archive`` of an older commit), to
measure before and after. One JSON line per trial, then ``SUMMARY n tried k held m broke``.
"""
import json, os, signal, subprocess, sys, time
from pathlib import Path
args = [a for a in sys.argv[1:] if not a.startswith("--src")]
SRC = next((a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--src=")), None)
OUT = Path(args[0]).resolve()
PY = sys.executable
ENV = dict(os.environ, HYDRA_FULL_ERROR="0", **({"PYTHONPATH": SRC} if SRC else {}))
SMALL = ["env=empty", "planner=straight"]
res = []

def _dfl():  # a foreground command's signals: not inherited as ignored from a background launcher
    for s in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM, signal.SIGUSR2):
        signal.signal(s, signal.SIG_DFL)

def procs_in(pgid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                st = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
                if int(st[2]) == pgid and st[0] != "Z":
                    out.append(int(d))
            except (OSError, IndexError):
                pass
    return out

def record(kind, sig, when, rc, status, left, expect_rc, note=""):
    held = rc == expect_rc and not left and status in (None, "interrupted")
    res.append(dict(kind=kind, sig=sig, when=when, rc=rc, status=status, left=len(left), held=held, note=note))
    print(json.dumps(res[-1]), flush=True)
    for p in left:
        try: os.kill(p, signal.SIGKILL)
        except OSError: pass

def single(sig, delay, t_max=3.0, n=0):
    run = OUT / f"single-{sig}-{delay}-{n}"
    p = subprocess.Popen([PY, "-m", "navexp.run", *SMALL, f"env.t_max_s={t_max}", "tracker.v_r=0.0002",
                          f"hydra.run.dir={run}"], cwd=OUT, env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_dfl)
    time.sleep(delay)
    p.send_signal(sig)
    try:
        out, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill(); out, err = p.communicate()
    time.sleep(0.3)
    left = procs_in(p.pid)
    st = None
    if (run / "summary.json").exists():
        s = json.loads((run / "summary.json").read_text()); st = s["status"]
        if st == "interrupted" and s.get("finished") is not False: st = "interrupted(finished:true)"
    record("single", signal.Signals(sig).name, delay, p.returncode, st, left, 128 + sig, err.strip().splitlines()[-1:] )

def sweep(sig, n=0):
    sd = OUT / f"sweep-{sig}-{n}"
    sd.mkdir(parents=True, exist_ok=True)
    p = subprocess.Popen([PY, "-m", "navexp.run", "-m", *SMALL, "env.t_max_s=120", "tracker.v_r=0.0002", "seed=0,1,2",
                          "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sd}"], cwd=OUT, env=ENV,
                         stdout=open(sd / "out.txt", "w"), stderr=subprocess.STDOUT, text=True, start_new_session=True, preexec_fn=_dfl)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(sd.glob("*/run.mcap"))) < 2:
        time.sleep(0.2)
    time.sleep(1.0)
    p.send_signal(sig)
    try:
        p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill(); p.wait()
    t = time.time()
    left = procs_in(p.pid)
    while left and time.time() - t < 10:
        time.sleep(0.5); left = procs_in(p.pid)
    sts = sorted(json.loads(f.read_text())["status"] for f in sd.glob("*/summary.json"))
    expect = 128 + sig if sig != signal.SIGKILL else -9
    st = "interrupted" if all(s in ("interrupted", "ok") for s in sts) else str(sts)
    record("sweep", signal.Signals(sig).name, "running", p.returncode, st, left, expect, str(sts))

OUT.mkdir(parents=True, exist_ok=True)
which = args[1] if len(args) > 1 else "all"
if which in ("all", "sweep"):
    for s in (signal.SIGKILL, signal.SIGUSR2, signal.SIGHUP, signal.SIGTERM):
        sweep(s)
if which in ("all", "single"):
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2, signal.SIGHUP):
        for d in (0.05, 0.3, 0.8, 1.5, 2.5, 4.0):
            single(s, d)
if which == "late":  # the episode phase (planning, steps), and around its end
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2, signal.SIGHUP):
        for d in (6.0, 10.0, 15.0):
            single(s, d, t_max=120.0)
print("SUMMARY", len(res), "tried", sum(r["held"] for r in res), "held", sum(not r["held"] for r in res), "broke")
