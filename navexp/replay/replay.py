"""Replay a logged run from its MCAP file alone (I/O layer).

    python -m navexp.replay <run.mcap> [-o DIR] [--animate] [--verify] [--frames N]

Draws ``trajectory.png`` (obstacles, planned path, reference and actual
trajectory) and ``signals.png`` (posture errors, velocities against their
targets, torques, mode, clearance, avoider and RBF signals where logged);
``--animate`` writes ``replay.gif`` (Pillow; ``replay.mp4`` too when ffmpeg is
on PATH). ``--verify`` re-simulates the run from the config stored in the log
(parsed safely, see :mod:`navexp.log.reader`) through :func:`navexp.app.execute.execute`
into a temporary folder and compares every ``/state`` payload byte for byte.

Exit status: 0 done / exact match, 1 mismatch, 2 bad input (unreadable,
truncated or hostile log, invalid stored config, a salvaged log, a re-simulation estimated above
``--budget-s``), 3 not verified (the re-simulation ran out of ``--budget-s``), 128 + the signal when
stopped by SIGINT/SIGTERM/SIGUSR2/SIGHUP (docs/outputs.md#out-verify).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

from navexp.log.reader import LogError, NavexpLog, decode_state, read_log
from .plots import draw_bounds, draw_circles, draw_obstacles, draw_reference, has_reference, pyplot

__all__ = ["main", "draw_figures", "trajectory_figure", "signals_figure", "animate", "verify", "VerifyResult"]


def _finite_any(a) -> bool:
    a = np.asarray(a, dtype=float)
    return a.size > 0 and bool(np.isfinite(a).any())


def _scene(log: NavexpLog):
    """(config or None, World or None): the stored config's obstacles (with its ``env.scene``'s start, goal and
    known obstacles) plus the unknown ones its ``env.layout`` places along the logged path (regenerated as the
    episode generated them)."""
    try:
        cfg = log.run_config()
    except LogError:
        return None, None
    from navexp.episode.loop import layout_obstacles
    from navexp.sim.world import World

    env = cfg.env
    path = log.reference_path()
    try:
        layout = layout_obstacles(env, path) if path is not None and len(path) >= 2 else []
    except RuntimeError:  # the run itself ended `error` for this: nothing was placed
        layout = []
    return cfg, World(env.bounds, list(env.obstacles) + layout, env.robot.radius, env.sensors)


def _draw_world(ax, world, t: float):
    """The walls and the obstacles where they are at ``t``; returns the obstacle patches."""
    if world is None:
        return []
    draw_bounds(ax, world.bounds)
    return draw_circles(ax, world.circles_at(t), world.known)


def draw_figures(log: NavexpLog, out_dir: Path) -> List[Path]:
    """Write trajectory.png and signals.png for ``log`` into ``out_dir``; return the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, world = _scene(log)
    return [_trajectory_figure(log, cfg, world, out_dir / "trajectory.png"),
            _signals_figure(log.state, cfg, out_dir / "signals.png")]


def _trajectory_figure(log: NavexpLog, cfg, world, p: Path) -> Path:
    """The scene, the planned path, the reference and the robot's path, drawn into ``p``."""
    plt = pyplot()
    fig = trajectory_figure(log, cfg, world)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def trajectory_figure(log: NavexpLog, cfg, world):
    """The Figure of :func:`_trajectory_figure` (not saved): the reference broken at Rule 1's jumps (dotted
    connectors, in the legend), none for a vehicle-alone run (``avoider_only``)."""
    plt = pyplot()
    from matplotlib.patches import Circle

    s = log.state
    t = s["t"]
    names = s.dtype.names

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    if world is not None:
        draw_bounds(ax, world.bounds)
        draw_obstacles(ax, world.circles0, world.velocities, world.known, t_end=float(t[-1]) if len(t) else None,
                       t_marks=())
    path = log.reference_path()
    follows = cfg is None or has_reference(cfg.avoider_only)  # the vehicle alone (avoider_only) follows none
    if follows and path is not None and len(path):
        ax.plot(path[:, 0], path[:, 1], "o-", color="tab:green", ms=3, lw=1, label="planned path")
    if follows:
        draw_reference(ax, s["x_ref"], s["y_ref"], s["ref_index"] if "ref_index" in names else None,
                       _max_ref_step(cfg), color="tab:blue")
    ax.plot(s["x"], s["y"], "-", color="tab:red", lw=1.5, label="robot (point C)")
    if "mode" in names and _finite_any(s["mode"]):
        av = s["mode"] == 1
        if av.any():
            ax.plot(np.where(av, s["x"], np.nan), np.where(av, s["y"], np.nan), "-", color="m", lw=3,
                    alpha=0.6, label="avoid mode")
    if cfg is not None:
        ax.plot(*cfg.env.start[:2], "kx", ms=9, label="start")
        ax.plot(*cfg.env.goal, "k*", ms=12, label="goal")
        if len(s):
            ax.add_patch(Circle((s["x"][-1], s["y"][-1]), cfg.env.robot.radius, fill=False, color="tab:red"))
    if cfg is not None and cfg.env.mass_change.time_s is not None and len(s):
        k = int(np.searchsorted(t, cfg.env.mass_change.time_s))
        if k < len(s):
            ax.plot(s["x"][k], s["y"][k], "ko", ms=6, label="mass change")
    status = log.result.get("status", "?")
    ax.set_title(_wrap_at_commas(f"{Path(log.path).parent.name}: {status}, {len(s)} steps", 70), fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def _wrap_at_commas(text: str, width: int) -> str:
    """``text`` in lines of at most ``width`` characters, broken after commas (a job folder's name has no
    spaces: key=value,key=value,...); a longer piece stays whole."""
    lines, cur = [], ""
    for piece in text.split(","):
        add = piece if not cur else "," + piece
        if cur and len(cur) + len(add) > width:
            lines.append(cur + ",")
            cur = piece
        else:
            cur += add
    return "\n".join(lines + [cur])


def _max_ref_step(cfg) -> Optional[float]:
    """How far the reference moves in one control step (v_r T0), for logs without ``ref_index``."""
    try:
        return 1.001 * float(cfg.tracker.v_r) * float(cfg.env.T0)
    except (AttributeError, TypeError, ValueError):
        return None


def _signals_figure(s, cfg, p: Path) -> Path:
    """One panel per logged signal against time, drawn into ``p``."""
    plt = pyplot()
    fig = signals_figure(s, cfg)
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def signals_figure(s, cfg):
    """The Figure of :func:`_signals_figure` (not saved): every y label with its unit; e1, e2 [m] and e3
    [rad] on separate axes."""
    plt = pyplot()
    t = s["t"]
    names = s.dtype.names

    panels = []
    if "e" in names and s["e"].ndim == 2 and s["e"].shape[1] == 3:  # e1, e2 in metres, e3 in radians
        panels.append(("posture error e1, e2\neq. (16) [m]", [(s["e"][:, 0], "e1 (along)"), (s["e"][:, 1], "e2 (lateral)")]))
        panels.append(("heading error e3\neq. (16) [rad]", [(s["e"][:, 2], "e3")]))
    if cfg is None or has_reference(cfg.avoider_only):
        panels.append(("tracking error\n|C − ref| [m]", [(np.hypot(s["x"] - s["x_ref"], s["y"] - s["y_ref"]), "|e|")]))
    for a, b, lab in (("v", "v_t", "v [m/s]"), ("omega", "omega_t", "ω [rad/s]")):
        if a in names:
            panels.append((lab, [(s[a], a)] + ([(s[b], b)] if b in names else [])))
    for f, lab in (("tau", "torque [N·m]"), ("tau_n", "RBF τ_n [N·m]"), ("v_wheel", "wheel speed [m/s]"),
                   ("clearance", "clearance [m]"), ("mode", "mode [–]\n(1 = avoid)"), ("frustration", "frustration f [–]"),
                   ("gamma", "γ [–]"), ("rbf_centers", "RBF centres [count]"), ("mass", "mass [kg]")):
        if f in names and _finite_any(s[f]):
            col = s[f]
            if col.ndim == 2:
                panels.append((lab, [(col[:, i], f"{f}[{i}] ({'right' if i == 0 else 'left'})" if col.shape[1] == 2
                                      else f"{f}[{i}]") for i in range(col.shape[1])]))
            else:
                panels.append((lab, [(col, f)]))
    n = len(panels)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.6 * n + 0.6), sharex=True, squeeze=False)
    for ax, (lab, series) in zip(axes[:, 0], panels):
        for y, name in series:
            ax.plot(t, y, lw=0.9, label=name)
        ax.set_ylabel(lab, fontsize=7)
        ax.tick_params(labelsize=7)
        if len(series) > 1:
            ax.legend(fontsize=6, loc="upper right")
        if cfg is not None and cfg.env.mass_change.time_s is not None:
            ax.axvline(cfg.env.mass_change.time_s, color="k", lw=0.6, ls=":")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def animate(log: NavexpLog, out_dir: Path, frames: int = 60) -> List[Path]:
    """Write replay.gif (subsampled to at most ``frames`` frames), and replay.mp4 when ffmpeg exists."""
    plt = pyplot()
    from matplotlib.patches import Circle
    from PIL import Image

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    s = log.state
    if len(s) == 0:
        raise LogError("nothing to animate: the log has no /state messages")
    cfg, world = _scene(log)
    idx = np.unique(np.linspace(0, len(s) - 1, max(2, min(frames, len(s)))).round().astype(int))
    rr = cfg.env.robot.radius if cfg is not None else 0.04
    fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=80)
    obst = _draw_world(ax, world, 0.0)
    path = log.reference_path()
    follows = cfg is None or has_reference(cfg.avoider_only)  # the vehicle alone follows no path nor point
    if follows and path is not None and len(path):
        ax.plot(path[:, 0], path[:, 1], "o-", color="tab:green", ms=2, lw=0.8)
    if cfg is not None:
        ax.plot(*cfg.env.goal, "k*", ms=10)
    trail, = ax.plot([], [], "-", color="tab:red", lw=1.2)
    refpt, = ax.plot([], [], "o", color="tab:blue", ms=4)
    body = Circle((s["x"][0], s["y"][0]), rr, fill=False, color="tab:red")
    ax.add_patch(body)
    head, = ax.plot([], [], "-", color="k", lw=1)
    ax.set_aspect("equal")
    if world is not None:
        xmin, xmax, ymin, ymax = world.bounds
        ax.set_xlim(xmin - 0.05, xmax + 0.05)
        ax.set_ylim(ymin - 0.05, ymax + 0.05)
    title = ax.set_title("", fontsize=8)
    images = []
    for k in idx:
        x, y, th = s["x"][k], s["y"][k], s["theta"][k]
        trail.set_data(s["x"][:k + 1], s["y"][:k + 1])
        if follows:  # the vehicle alone (avoider_only) follows no reference point
            refpt.set_data([s["x_ref"][k]], [s["y_ref"][k]])
        body.center = (x, y)
        head.set_data([x, x + rr * math.cos(th)], [y, y + rr * math.sin(th)])
        if world is not None and world.moving:
            for patch, c in zip(obst, world.circles_at(float(s["t"][k]))):
                patch.center = (c[0], c[1])
        title.set_text(f"t = {s['t'][k]:.2f} s")
        fig.canvas.draw()
        buf = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(buf[:, :, :3].copy()))
    plt.close(fig)
    sim = float(s["t"][-1] - s["t"][0]) if len(s) > 1 else 1.0
    dur = int(min(200, max(40, 1000 * sim / len(images))))
    p = out_dir / "replay.gif"
    images[0].save(p, save_all=True, append_images=images[1:], duration=dur, loop=0, optimize=True)
    written = [p]
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg:
        import subprocess

        with tempfile.TemporaryDirectory() as td:
            for i, im in enumerate(images):
                im.save(Path(td) / f"f{i:05d}.png")
            mp4 = out_dir / "replay.mp4"
            r = subprocess.run([ffmpeg, "-y", "-loglevel", "error", "-framerate", f"{1000 / dur:.3f}", "-i",
                                str(Path(td) / "f%05d.png"), "-pix_fmt", "yuv420p", "-vf",
                                "pad=ceil(iw/2)*2:ceil(ih/2)*2", str(mp4)], capture_output=True, timeout=120)
            if r.returncode == 0:
                written.append(mp4)
    return written


#: the default time budget of ``--verify`` (log reading and re-simulation), in seconds
VERIFY_BUDGET_S = 600.0
EXIT_MISMATCH, EXIT_BAD_INPUT, EXIT_OUT_OF_BUDGET = 1, 2, 3


class VerifyResult:
    """``code``: the exit status (0 match, 1 mismatch, 3 out of budget, 128 + the signal: interrupted)."""

    def __init__(self, match: bool, message: str, step: Optional[int] = None, field: Optional[str] = None,
                 code: Optional[int] = None):
        self.match, self.message, self.step, self.field = match, message, step, field
        self.code = code if code is not None else (0 if match else EXIT_MISMATCH)

    def __repr__(self):
        return f"VerifyResult(match={self.match}, step={self.step}, field={self.field!r})"


def _first_field_difference(log_schema, fresh_schema, a: bytes, b: bytes):
    """(field, logged value, fresh value) of the first field that differs between two payloads."""
    try:
        ra = decode_state(log_schema, [a])
    except LogError:
        return "<payload>", "undecodable", "decodable"
    rb = decode_state(fresh_schema, [b])
    for name in rb.dtype.names:
        if name not in ra.dtype.names:
            return name, "absent", rb[name][0]
        va, vb = np.asarray(ra[name][0]), np.asarray(rb[name][0])
        if va.shape != vb.shape:
            return name, f"shape {va.shape}", f"shape {vb.shape}"
        if va.tobytes() != vb.tobytes():
            if va.ndim:
                i = int(np.flatnonzero(va.view(np.uint64) != vb.view(np.uint64))[0])
                return f"{name}[{i}]", repr(float(va[i])), repr(float(vb[i]))
            return name, repr(float(va)), repr(float(vb))
    extra = [n for n in ra.dtype.names if n not in rb.dtype.names]
    if extra:
        return extra[0], "present", "absent in current schema"
    return "<encoding>", "same values", "different bytes"


CROSS_BACKEND_TOL_M = 1e-6  # position tolerance of a re-simulation on another backend (numba <-> Python)


def _cross_backend(log: NavexpLog, fresh: NavexpLog, logged_backend: str, summary) -> "VerifyResult":
    """Compare across backends: the compiled (numba) and pure-Python kernels round differently (fused
    multiply-adds, libm), so bit-identity is not expected; positions must agree within CROSS_BACKEND_TOL_M."""
    a, b = log.state, fresh.state
    n = min(len(a), len(b))
    head = (f"CROSS-BACKEND comparison (log computed with {logged_backend}, re-simulated with "
            f"{summary.get('backend')}; not bit-identical by design, tolerance {CROSS_BACKEND_TOL_M:g} m on x, y)")
    if n == 0:
        return VerifyResult(False, f"{head}: MISMATCH, nothing to compare ({len(a)} vs {len(b)} steps)", 0, None)
    d = np.hypot(a["x"][:n] - b["x"][:n], a["y"][:n] - b["y"][:n])
    bad = np.flatnonzero(~(d <= CROSS_BACKEND_TOL_M))
    if len(bad):
        k = int(bad[0])
        return VerifyResult(False, f"{head}: MISMATCH from step {k} (t = {a['t'][k]:.4f} s): position differs by "
                                   f"{d[k]:.3g} m; max {np.nanmax(d):.3g} m", k, "x")
    if len(a) != len(b):
        return VerifyResult(False, f"{head}: MISMATCH in length ({len(a)} vs {len(b)} /state messages); the first "
                                   f"{n} agree within tolerance (max {d.max():.3g} m)", n, None)
    return VerifyResult(True, f"{head}: MATCH within tolerance, {n} steps, max position difference "
                              f"{d.max():.3g} m (status {summary['status']})")


def verify(log: NavexpLog, keep_dir: Optional[Path] = None, budget_s: float = VERIFY_BUDGET_S,
           t0: Optional[float] = None) -> VerifyResult:
    """Re-simulate ``log`` from its stored config and compare every /state payload, within ``budget_s`` seconds
    from ``t0`` (``time.monotonic()``; default now): a config estimated above it is refused (LogError), a
    re-simulation still running at its end is stopped (``code`` 3); a stop signal ends it ``interrupted``
    (``code`` 128 + the signal), never as a mismatch. A salvaged log is refused (LogError): its tail is lost, so
    the re-simulation cannot agree with it."""
    from navexp.app.execute import execute

    from navexp.config.budget import BudgetConf  # noqa: PLC0415
    from navexp.config.schema import ConfigError  # noqa: PLC0415
    from navexp.config.validate import validate  # noqa: PLC0415

    t0 = time.monotonic() if t0 is None else t0
    if "navexp.salvage" in log.metadata:
        raise LogError("cannot verify a salvaged log (the run's last steps are lost; replay draws it, --verify "
                       "needs the original run.mcap)")
    n_logged = len(log.state_raw)
    # a run that was itself stopped (a stop signal: `interrupted`) stopped at the end of a block of
    # log.flush_every steps: its re-simulation stops at the same step, and the logged steps are what is compared.
    # Its result record says how many steps it ran: a log holding fewer lost its tail, a mismatch as ever.
    logged_stop = log.result.get("status") == "interrupted"
    if logged_stop:
        try:
            ran = int(log.result.get("steps", n_logged))
        except ValueError:
            ran = n_logged
        if ran == 0 and n_logged == 0:
            raise LogError("cannot verify a run that was stopped before its first step (its log has no /state "
                           "message to compare; the re-simulation cannot stop before one block)")
        if ran != n_logged:
            return VerifyResult(False, f"MISMATCH in length: the logged run stopped after {ran} steps and its log "
                                       f"holds {n_logged} /state messages", min(ran, n_logged), None)
    cfg = log.config()  # LogError when the stored config is unsafe or invalid
    # in isolation: no path from the log is used (the planner cache it names, its output folders), the
    # re-simulation is bounded by the default resource budget (not the log's), its time by budget_s, and
    # stops at the logged run's stop (see above) or one block after the logged number of steps
    cfg.cache_dir = None
    cfg.budget = BudgetConf(time_s=budget_s)  # the default memory budget, and --verify's own time budget
    try:
        validate(cfg)
    except ConfigError as e:
        if str(e).startswith("budget.time_s"):
            raise LogError(f"cannot verify within --budget-s {budget_s:g}: {e}".replace(
                "raise budget.time_s", "raise --budget-s")) from None
        raise LogError(f"config: refused for re-simulation: {e}") from None
    try:
        overrides = json.loads(log.metadata.get("navexp.run", {}).get("overrides", "[]"))
        if not (isinstance(overrides, list) and all(isinstance(o, str) for o in overrides)):
            overrides = []
    except ValueError:
        overrides = []
    # any other run's re-simulation may go one block further, so that a log cut short is a mismatch in length
    cap = n_logged - 1 if logged_stop else n_logged + 1
    td = tempfile.mkdtemp(prefix="navexp-verify-") if keep_dir is None else str(keep_dir)
    try:
        left = budget_s - (time.monotonic() - t0)
        summary = execute(cfg, Path(td), overrides, step_cap=cap, time_cap_s=left)
        if summary["status"] == "interrupted" and summary.get("signal"):
            if summary["signal"] == "SIGALRM":
                return VerifyResult(False, f"NOT VERIFIED: the re-simulation ran out of its time budget "
                                           f"(--budget-s {budget_s:g}) after {summary['steps']} of "
                                           f"{len(log.state_raw)} steps ({summary['reason']})",
                                    code=EXIT_OUT_OF_BUDGET)
            sig = getattr(signal, summary["signal"], signal.SIGTERM)
            return VerifyResult(False, f"interrupted by {summary['signal']} after {summary['steps']} of "
                                       f"{len(log.state_raw)} steps: not verified", code=128 + int(sig))
        fresh = read_log(Path(td) / "run.mcap")
        logged_backend = log.metadata.get("navexp.run", {}).get("backend", "numba")
        if logged_backend != summary.get("backend"):
            return _cross_backend(log, fresh, logged_backend, summary)
        a, b = log.state_raw, fresh.state_raw
        n = min(len(a), len(b))
        for k in range(n):
            if a[k] != b[k]:
                f, va, vb = _first_field_difference(log.state_schema, fresh.state_schema, a[k], b[k])
                t = fresh.state["t"][k] if len(fresh.state) > k else float("nan")
                return VerifyResult(False, f"MISMATCH at step {k} (t = {t:.4f} s), field {f}: logged {va}, "
                                           f"re-simulated {vb}", k, f)
        if len(a) != len(b):
            return VerifyResult(False, f"MISMATCH in length: log has {len(a)} /state messages, re-simulation "
                                       f"{len(b)} (status {summary['status']}: {summary['reason']}); the first "
                                       f"{n} are identical", n, None)
        lt = np.array_equal(log.state_log_time, fresh.state_log_time)
        if not lt:
            k = int(np.flatnonzero(log.state_log_time != fresh.state_log_time)[0])
            return VerifyResult(False, f"MISMATCH in log_time at step {k}", k, "log_time")
        logged_status = log.result.get("status")
        if logged_status is not None and logged_status != summary["status"]:
            return VerifyResult(False, f"MISMATCH in result: logged {logged_status}, re-simulated "
                                       f"{summary['status']}", n, "status")
        if logged_stop:
            return VerifyResult(True, f"EXACT MATCH: {n} /state messages identical byte for byte (the logged run "
                                      f"was stopped there, {log.result.get('reason') or 'interrupted'}; its "
                                      f"re-simulation stopped at the same step)")
        return VerifyResult(True, f"EXACT MATCH: {n} /state messages identical byte for byte "
                                  f"(status {summary['status']})")
    finally:
        if keep_dir is None:
            shutil.rmtree(td, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m navexp.replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("mcap", help="a run.mcap written by navexp")
    ap.add_argument("-o", "--out", default=None, help="output folder (default: beside the log, replay/)")
    ap.add_argument("--animate", action="store_true", help="also write replay.gif (and .mp4 with ffmpeg)")
    ap.add_argument("--frames", type=int, default=60, help="frames of the animation (default 60)")
    ap.add_argument("--verify", action="store_true", help="re-simulate and compare every /state message")
    ap.add_argument("--no-figures", action="store_true", help="with --verify: skip the figures")
    ap.add_argument("--budget-s", type=float, default=VERIFY_BUDGET_S, metavar="S",
                    help=f"with --verify: its time budget in seconds, reading and re-simulation (default "
                         f"{VERIFY_BUDGET_S:g}); a log estimated above it is refused, one still running is stopped")
    args = ap.parse_args(argv)
    if not (math.isfinite(args.budget_s) and args.budget_s > 0):
        print(f"navexp.replay: error: --budget-s: must be a positive number of seconds, got {args.budget_s:g}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    from navexp.app import signals  # noqa: PLC0415

    t0 = time.monotonic()
    old = signals.catch_early() if args.verify else {}  # a stop signal latches: checked below
    try:
        try:
            code = _main(args, t0)
        except LogError as e:
            print(f"navexp.replay: error: {e}", file=sys.stderr)
            code = EXIT_BAD_INPUT
        except Exception as e:  # noqa: BLE001 - never a traceback for a bad file
            msg = str(e).splitlines()[0][:200] if str(e) else ""
            print(f"navexp.replay: error: cannot replay {args.mcap}: {type(e).__name__}: {msg}", file=sys.stderr)
            code = EXIT_BAD_INPUT
        sig = signals.received() if args.verify else None
        if sig is not None and code < 128:  # stopped outside the re-simulation (reading, comparing)
            print(f"navexp.replay: interrupted by {signal.Signals(sig).name}: not verified")
            return 128 + int(sig)
        return code
    finally:
        signals.restore(old)


def _main(args, t0: float) -> int:
    """Replay (and verify) the log named by ``args``; the exit status (LogError for a bad log)."""
    log = read_log(args.mcap, strict=True)
    log.config()  # refuse a log whose stored config is unsafe or does not match the schemas
    out = Path(args.out) if args.out else Path(args.mcap).resolve().parent / "replay"
    if not (args.verify and args.no_figures):
        if len(log.state_raw) == 0:
            raise LogError(f"{args.mcap}: the log has no /state messages")
        for p in draw_figures(log, out):
            print(f"navexp.replay: wrote {p}")
        if args.animate:
            for p in animate(log, out, frames=max(2, args.frames)):
                print(f"navexp.replay: wrote {p}")
    if args.verify:
        res = verify(log, budget_s=args.budget_s, t0=t0)
        print(f"navexp.replay: {res.message}")
        return res.code
    return 0


if __name__ == "__main__":
    sys.exit(main())
