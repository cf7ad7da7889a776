"""The local-planner baselines (dwa, apf, vfh, orca) against independent computations: DWA's choice inside its
window and admissible by a separate fine simulation, and the brute-force optimum with no obstacle; APF's force
against a finite-difference gradient of the potential; VFH's valley against the free arcs found on the continuous
circle; ORCA's velocity outside the truncated velocity obstacle and equal to the hand-computed head-on answer.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from navexp.avoider import AvoiderParams, make_avoider
from navexp.avoider.apf import apf_force
from navexp.avoider.dwa import dwa_choose
from navexp.avoider.orca import in_truncated_vo, realise
from navexp.avoider.vfh import vfh_steer
from testkit import need_package

RADIUS, RANGE, R, D, V_MAX, W_MAX = 0.04, 0.08, 0.036, 0.02, 0.4, 1.57


def percept(**kw):
    base = dict(R=R, d=D, radius=RADIUS, v_max=V_MAX, omega_max=W_MAX, range_m=RANGE, from_surface=True,
                x=0.0, y=0.0, th=0.0, v=0.0, w=0.0, t=0.0, gx=1.0, gy=0.0)
    base.update(kw)
    return SimpleNamespace(**base)


def lit_points(S, n=5):
    """The test's own obstacle points: n per lit sector on its arc (S1 leftmost: bearings 90°..54°, ...)."""
    out = []
    for i, s in enumerate(S):
        if s > 0:
            r = RADIUS + (1 - s) * RANGE
            for j in range(n):
                a = math.radians(90 - 36 * (i + 1) + 36 * j / (n - 1))
                out.append((r * math.cos(a), r * math.sin(a)))
    return np.array(out).reshape(-1, 2)


def c_path(v, w, T, h=1e-3):
    """Poses (t, x, y, θ) of C under constant (v, ω) by RK4 steps of eq. (1) (not the closed form the kernel
    uses); ``v``, ``w`` may be arrays of candidates: then x, y, θ are (steps + 1, candidates)."""
    v, w = np.asarray(v, float), np.asarray(w, float)

    def f(th):
        return v * np.cos(th) - D * w * np.sin(th), v * np.sin(th) + D * w * np.cos(th)

    n = int(round(T / h))
    x, y, th = np.zeros_like(v), np.zeros_like(v), np.zeros_like(v)
    xs, ys, ths = [x], [y], [th]
    for _ in range(n):  # θ' = ω is constant: θ at the stages is exact; x, y by RK4
        k1, k2, k4 = f(th), f(th + 0.5 * h * w), f(th + h * w)
        x = x + h / 6 * (k1[0] + 4 * k2[0] + k4[0])
        y = y + h / 6 * (k1[1] + 4 * k2[1] + k4[1])
        th = th + h * w
        xs.append(x), ys.append(y), ths.append(th)
    return np.arange(n + 1) * h, np.array(xs), np.array(ys), np.array(ths)


def dwa_avoider(**kw):
    a = make_avoider(AvoiderParams(name="dwa", **kw))
    a.bind(percept())
    return a


# -- DWA ------------------------------------------------------------------------------------------------------

reading = st.one_of(st.just(0.0), st.floats(0.0, 1.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(v0=st.floats(-0.05, 0.45), w0=st.floats(-2.0, 2.0), S=st.lists(reading, min_size=5, max_size=5),
       gx=st.floats(-1.0, 1.0), gy=st.floats(-1.0, 1.0))
def test_dwa_choice_stays_in_its_dynamic_window_and_is_admissible(v0, w0, S, gx, gy):
    a = dwa_avoider()
    p = a.params
    dt, acc, alpha, vmax = p.dwa_period_s, p.dwa_accel_mps2, p.dwa_alpha_radps2, p.dwa_v_max_mps
    pts = lit_points(S)
    v, w, _, n_ok = dwa_choose(v0, w0, gx, gy, pts, a.consts)
    # the window, computed here from its definition (a velocity outside the bounds: the nearest bound)
    vlo, vhi = max(0.0, v0 - acc * dt), min(vmax, v0 + acc * dt)
    if vlo > vhi:
        vlo = vhi = 0.0 if v0 < 0 else vmax
    wlo, whi = max(-W_MAX, w0 - alpha * dt), min(W_MAX, w0 + alpha * dt)
    if wlo > whi:
        wlo = whi = -W_MAX if w0 < 0 else W_MAX
    eps = 1e-12
    assert vlo - eps <= v <= vhi + eps and wlo - eps <= w <= whi + eps
    if n_ok == 0:
        return  # braking: nothing admissible
    assert abs(v + R * w) <= V_MAX + 1e-9 and abs(v - R * w) <= V_MAX + 1e-9  # each wheel within its bound
    # admissible by a separate fine simulation: the free path length before C's disk (radius + margin) meets a
    # point it approaches
    reach = RADIUS + p.dwa_margin_m
    t, x, y, _ = c_path(v, w, p.dwa_horizon_s)
    d0 = np.hypot(pts[:, 0], pts[:, 1]) if len(pts) else np.zeros(0)
    dist = math.inf
    t_hit = math.inf
    if len(pts):
        dd = np.hypot(pts[None, :, 0] - x[:, None], pts[None, :, 1] - y[:, None])
        hit = np.any(dd < np.minimum(reach, d0)[None, :] - 1e-6, axis=1)
        if hit.any():
            k = int(np.argmax(hit))
            dist = float(np.hypot(np.diff(x[:k + 1]), np.diff(y[:k + 1])).sum())
            t_hit = t[k]
    step = 0.01 * (abs(v) + D * abs(w))  # the kernel checks contact every 10 ms of the arc
    assert v * dt + v * v / (2 * acc) <= dist + step + 1e-9
    assert abs(w) <= 2 * alpha * max(0.0, t_hit - dt) + 2 * alpha * 0.01 + 1e-9


@pytest.mark.parametrize("v0,w0,gx,gy", [(0.1, 0.0, 0.5, 0.3), (0.2, 0.5, -0.2, -0.6), (0.0, -1.0, 1.0, 0.05)])
def test_dwa_with_no_obstacle_picks_the_brute_force_optimum(v0, w0, gx, gy):
    a = dwa_avoider()
    p = a.params
    v, w, best, n_ok = dwa_choose(v0, w0, gx, gy, np.zeros((0, 2)), a.consts)
    dt = p.dwa_period_s
    vs = np.linspace(max(0.0, v0 - p.dwa_accel_mps2 * dt), min(p.dwa_v_max_mps, v0 + p.dwa_accel_mps2 * dt),
                     p.dwa_nv)
    ws = np.linspace(max(-W_MAX, w0 - p.dwa_alpha_radps2 * dt), min(W_MAX, w0 + p.dwa_alpha_radps2 * dt), p.dwa_nw)
    V, W = np.meshgrid(vs, ws, indexing="ij")
    keep = (np.abs(V + R * W) <= V_MAX) & (np.abs(V - R * W) <= V_MAX)  # each wheel within its bound
    V, W = V[keep], W[keep]
    _, x, y, th = c_path(V, W, p.dwa_horizon_s)
    err = (np.arctan2(gy - y[-1], gx - x[-1]) - th[-1] + np.pi) % (2 * np.pi) - np.pi
    G = p.dwa_heading_w * (1 - np.abs(err) / np.pi) + p.dwa_clearance_w * 1.0 + p.dwa_velocity_w * V / p.dwa_v_max_mps
    scored = [(g, vv, ww) for g, vv, ww in zip(G, V, W)]
    g_best, v_best, w_best = max(scored)
    assert n_ok == len(scored)
    assert best == pytest.approx(g_best, abs=1e-9)  # RK4 at 1 ms against the kernel's closed form
    assert (v, w) == (pytest.approx(v_best, abs=1e-12), pytest.approx(w_best, abs=1e-12))


def test_dwa_runs_at_its_own_rate_and_holds_its_command():
    a = dwa_avoider(dwa_period_s=0.05)
    a.percept.v, a.percept.gy = 0.1, 0.5
    cmds = [a.step([0.0, 0.0, 0.3, 0.0, 0.0], [0.0] * 5, 0.005) for _ in range(40)]  # 0.2 s of 5 ms periods
    assert a.solves == 4
    assert all(cmds[k] == cmds[10 * (k // 10)] for k in range(40))
    a.update_amygdala([0.0] * 5, 0.005)  # tracking mode in between: the next avoid call solves at once
    a.step([0.0] * 5, [0.0] * 5, 0.005)
    assert a.solves == 5


# -- APF ------------------------------------------------------------------------------------------------------

def potential(px, py, S, g, eta, rho0, zeta, dstar):
    """U at the robot position (px, py) (robot frame of the readings), obstacle points fixed where the readings
    put them (one per sector, on its centre line)."""
    rg = math.hypot(g[0] - px, g[1] - py)
    u = 0.5 * zeta * rg * rg / dstar if rg <= dstar else zeta * rg - 0.5 * zeta * dstar
    for i, s in enumerate(S):
        if s > 0:
            a = math.radians(72 - 36 * i)
            r = RADIUS + (1 - s) * RANGE
            rho = math.hypot(r * math.cos(a) - px, r * math.sin(a) - py) - RADIUS
            if rho <= rho0:
                u += 0.5 * eta * (1 / rho - 1 / rho0) ** 2
    return u


@pytest.mark.parametrize("S,g", [([0.0, 0.5, 0.0, 0.25, 0.0], (0.3, 0.1)),
                                 ([0.7, 0.0, 0.4, 0.0, 0.9], (0.05, -0.04)),  # the goal within d*: quadratic
                                 ([0.0, 0.0, 0.0, 0.0, 0.0], (-0.4, 0.2))])
def test_apf_force_is_the_negative_gradient_of_the_potential(S, g):
    kw = dict(eta=1e-4, rho0=0.08, zeta=1.0, dstar=0.1)
    fx, fy = apf_force(S, g[0], g[1], RADIUS, RANGE, True, **kw)
    h = 1e-7
    gx = (potential(h, 0, S, g, **kw) - potential(-h, 0, S, g, **kw)) / (2 * h)
    gy = (potential(0, h, S, g, **kw) - potential(0, -h, S, g, **kw)) / (2 * h)
    assert (fx, fy) == (pytest.approx(-gx, rel=1e-5, abs=1e-7), pytest.approx(-gy, rel=1e-5, abs=1e-7))


def test_apf_command_follows_the_force():
    a = make_avoider(AvoiderParams(name="apf"))
    a.bind(percept(gx=0.3, gy=0.1))
    S = [0.0, 0.5, 0.0, 0.25, 0.0]
    vr, vl = a.step(S, [0.0] * 5, 0.005)
    fx, fy = apf_force(S, 0.3, 0.1, RADIUS, RANGE, True, 1e-4, 0.08, 1.0, 0.1)
    v, w = 0.5 * (vr + vl), (vr - vl) / (2 * R)
    assert v == pytest.approx(min(V_MAX, max(0.0, 0.25 * fx)))
    assert w == pytest.approx(max(-W_MAX, min(W_MAX, 4.0 * math.atan2(fy, fx))))


# -- VFH ------------------------------------------------------------------------------------------------------

def free_arcs(S, safety):
    """The free directions on the continuous circle (radians in [0, 2π)): the complement of the union of every
    lit sector's wedge widened by its enlargement angle, found by sampling at 0.01° (no bins)."""
    phi = np.radians(np.arange(0, 360, 0.01))
    blocked = np.zeros(phi.size, bool)
    for i, s in enumerate(S):
        if s > 0:
            r = RADIUS + (1 - s) * RANGE
            gam = math.asin(min(1.0, (RADIUS + safety) / r))
            lo, hi = math.radians(90 - 36 * (i + 1)) - gam, math.radians(90 - 36 * i) + gam
            blocked |= np.mod(phi - lo, 2 * np.pi) <= hi - lo
    return phi, ~blocked


@settings(max_examples=40, deadline=None)
@given(S=st.lists(st.one_of(st.just(0.0), st.floats(0.05, 1.0)), min_size=5, max_size=5),
       goal=st.floats(-math.pi, math.pi))
@example(S=[1.0, 0.0, 0.0, 0.0, 1.0], goal=0.0)  # both sides in contact: everything blocked, even the rear
def test_vfh_steers_into_the_free_arc_nearest_the_goal(S, goal):
    bins, safety = 72, 0.01
    steer, _, valley = vfh_steer(S, goal, RADIUS, RANGE, True, bins, safety, 0, 1e-9, 18)
    phi, free = free_arcs(S, safety)
    if valley is None:  # nothing free in the bins: no bin centre is free on the continuous circle either
        centres = np.round(np.radians((np.arange(bins) + 0.5) * 5.0) / np.radians(0.01)).astype(int) % phi.size
        assert not free[centres].any()
        return
    # the free direction nearest the goal, on the continuous circle
    gap = np.abs((phi - goal + np.pi) % (2 * np.pi) - np.pi)
    nearest = phi[free][np.argmin(gap[free])]
    # VFH's steering lies in the same free arc as that direction (both ends of the arc by walking the samples)
    k0 = int(np.round(nearest / np.radians(0.01))) % phi.size
    k1 = int(np.round((steer % (2 * np.pi)) / np.radians(0.01))) % phi.size
    n = phi.size
    walk, k = 0, k0
    ok = False
    for direction in (1, -1):
        k, walk = k0, 0
        while free[k % n] and walk < n:
            if k % n == k1:
                ok = True
                break
            k += direction
            walk += 1
        if ok:
            break
    # bins are 5° wide: the steering may sit up to half a bin outside an arc edge the binning rounds
    if not ok:
        near_edge = min(abs((phi[j] - steer + np.pi) % (2 * np.pi) - np.pi) for j in np.flatnonzero(free))
        assert near_edge <= math.radians(2.5) + 1e-9, (S, goal, steer, nearest)


def test_vfh_picks_the_open_side_of_a_constructed_case():
    # left half blocked close (S1, S2 high), right open: the goal straight ahead lies behind the blocked left
    # arcs' enlargement; the free arc nearest it starts right of the blocked span
    S = [0.9, 0.8, 0.6, 0.0, 0.0]
    steer, _, valley = vfh_steer(S, 0.0, RADIUS, RANGE, True, 72, 0.01, 0, 1e-9, 18)
    phi, free = free_arcs(S, 0.01)
    edge = phi[free][np.argmin(np.abs((phi[free] + np.pi) % (2 * np.pi) - np.pi))]  # free direction nearest 0
    assert edge > math.pi  # on the right (negative bearing)
    wide = math.radians(18 * 5 / 2)
    assert steer == pytest.approx(edge - 2 * math.pi - wide, abs=math.radians(5))  # s_max/2 into the wide valley


# -- ORCA -----------------------------------------------------------------------------------------------------

@pytest.fixture
def pyrvo():
    need_package("pyrvo")  # the baselines extra (fails instead of skipping under CI=true)
    import pyrvo  # noqa: PLC0415

    return pyrvo


def orca_pair(pyrvo, pa, pb, va, vb, ra, rb, tau, vmax=1.0):
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(0.05)
    a = sim.add_agent(pa, 5.0, 10, tau, tau, ra, vmax, va)
    b = sim.add_agent(pb, 5.0, 10, tau, tau, rb, vmax, vb)
    sim.set_agent_pref_velocity(a, va)
    sim.set_agent_pref_velocity(b, vb)
    sim.do_step()
    return np.array(sim.get_agent_velocity(a).to_tuple()), np.array(sim.get_agent_velocity(b).to_tuple())


@pytest.mark.parametrize("pb,vb", [((1.0, 0.1), (-0.3, 0.0)), ((0.6, -0.5), (0.0, 0.4)), ((0.8, 0.0), (-0.2, 0.05))])
def test_orca_new_velocities_leave_the_truncated_velocity_obstacle(pyrvo, pb, vb):
    ra = rb = 0.1
    tau = 2.0
    va = (0.3, 0.0)
    assert in_truncated_vo(pb, np.subtract(va, vb), ra + rb, tau)  # on collision course before
    na, nb = orca_pair(pyrvo, (0.0, 0.0), pb, va, vb, ra, rb, tau)
    # geometry: the closest approach of the relative motion within τ, sampled finely
    w = na - nb
    t = np.linspace(0.0, tau, 20001)
    gap = np.hypot(pb[0] - w[0] * t, pb[1] - w[1] * t).min()
    assert gap >= (ra + rb) * (1 - 1e-4), gap


def test_orca_head_on_matches_the_hand_computation(pyrvo):
    # A at (-d, 0) and B at (d, 0) heading at each other at v; combined radius Rc, horizon τ. With
    # (D - Rc)/(2τ) < v < D/(2τ) (D = 2d) the relative velocity is inside the cut-off disc of the truncated VO:
    # u points straight back, each agent takes half, and the new velocity is the half-plane's border:
    # v_A' = ((D - Rc) / (2τ), 0), v_B' = -v_A'.
    d, r, tau, v = 0.5, 0.1, 2.0, 0.22
    na, nb = orca_pair(pyrvo, (-d, 0.0), (d, 0.0), (v, 0.0), (-v, 0.0), r, r, tau)
    expect = (2 * d - 2 * r) / (2 * tau)
    assert na == pytest.approx([expect, 0.0], abs=1e-6)
    assert nb == pytest.approx([-expect, 0.0], abs=1e-6)


@given(ux=st.floats(-0.3, 0.3), uy=st.floats(-0.3, 0.3), th=st.floats(-math.pi, math.pi))
@settings(max_examples=50, deadline=None)
def test_orca_velocity_is_realised_by_the_point_ahead_of_the_axle(ux, uy, th):
    v, w = realise(ux, uy, th, D, V_MAX, W_MAX)
    # eq. (1): the velocity of C is v e_θ + d ω e_⊥; within the bounds it is u, beyond them u scaled down
    cx, cy = v * math.cos(th) - D * w * math.sin(th), v * math.sin(th) + D * w * math.cos(th)
    assert abs(v) <= V_MAX + 1e-12 and abs(w) <= W_MAX + 1e-12
    k = max(1.0, abs(math.cos(th) * ux + math.sin(th) * uy) / V_MAX,
            abs(-math.sin(th) * ux + math.cos(th) * uy) / D / W_MAX)
    assert (cx, cy) == (pytest.approx(ux / k, abs=1e-12), pytest.approx(uy / k, abs=1e-12))
    # clip: the forward component of u kept (within v_max), the turn rate clipped alone
    vc, wc = realise(ux, uy, th, D, V_MAX, W_MAX, "clip")
    assert vc == pytest.approx(max(-V_MAX, min(V_MAX, math.cos(th) * ux + math.sin(th) * uy)), abs=1e-12)
    assert wc == pytest.approx(max(-W_MAX, min(W_MAX, (-math.sin(th) * ux + math.cos(th) * uy) / D)), abs=1e-12)


# -- bad input, the missing extra, a failing solver -----------------------------------------------------------

@pytest.mark.parametrize("key,value", [("dwa_nv", 1), ("dwa_period_s", 0.0), ("apf_rho0_m", -1.0),
                                       ("vfh_smax", 0), ("vfh_bins", 4), ("orca_engage", "maybe"),
                                       ("dwa_accel_mps2", math.inf)])
def test_a_bad_baseline_parameter_is_refused_naming_its_key(key, value):
    with pytest.raises(ValueError, match=rf"^{key}: "):
        AvoiderParams(name="dwa", **{key: value}).validate()


def test_orca_without_pyrvo_exits_2_naming_the_extra(tmp_path):
    (tmp_path / "sitecustomize.py").write_text("import sys\nsys.modules['pyrvo'] = None\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "navexp.run", "experiment=fig15_moving", "avoider=orca",
                        f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert "avoider.name" in lines[0] and "pyrvo" in lines[0] and "pip install 'navexp[baselines]'" in lines[0]


def test_a_failing_orca_solver_ends_the_run_error_with_its_message(pyrvo, tmp_path, monkeypatch):
    from navexp.app.compose import compose_run_config
    from navexp.app.execute import execute

    class Broken:  # pyrvo's simulator, failing in its step as a solver would
        def __getattr__(self, name):
            if name == "do_step":
                def fail():
                    raise RuntimeError("RVO2 failed: forced")
                return fail
            return lambda *a, **k: 0

    monkeypatch.setattr(pyrvo, "RVOSimulator", Broken)
    cfg = compose_run_config(["hydra/launcher=basic", "experiment=fig15_moving", "avoider=orca", "env.t_max_s=8",
                              "cache_dir=null", "avoider.orca_engage=sensors"], validate=False)
    s = execute(cfg, tmp_path / "run")
    assert s["status"] == "error" and "RVO2 failed: forced" in s["reason"], s["reason"]


def test_baseline_parameters_enter_the_config_hash_only_off_their_defaults():
    from navexp.app.provenance import config_hash

    base = {"avoider": {"name": "dwa", "K": 0.7, "dwa_nv": 11, "apf_eta": 1e-4}, "seed": 0}
    bare = {"avoider": {"name": "dwa", "K": 0.7}, "seed": 0}  # as a config before the baselines had parameters
    assert config_hash(base) == config_hash(bare)
    changed = {"avoider": {**base["avoider"], "dwa_nv": 21}, "seed": 0}
    assert config_hash(changed) != config_hash(base)


def test_vfh_smoothing_is_the_papers_window_summed_in_order():
    """h'_k = sum over j = -l..l of h_{k+j} (l + 1 - |j|) / (2l + 1), wrapped (Borenstein & Koren's smoothing),
    written out per bin and summed from 0 in the order j = -l..l: the bits the compiled VFH repeats."""
    from navexp.avoider.vfh import _smooth

    rng = np.random.default_rng(2)
    for l in (0, 1, 2, 5, 8, 17):
        h = np.where(rng.random(36) < 0.5, 0.0, rng.random(36) * 3.0)
        want = []
        for k in range(36):
            acc = 0.0
            for j in range(-l, l + 1):
                acc += h[(k + j) % 36] * ((l + 1 - abs(j)) / (2 * l + 1))
            want.append(acc if l else h[k])
        assert np.array_equal(np.array(want).view(np.uint64), _smooth(h, l).view(np.uint64)), l
