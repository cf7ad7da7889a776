"""Tests of navexp.sim.plant against independent references.

References used: the full matrix form (2)-(3) solved as a KKT system and
integrated by scipy's DOP853 at tight tolerances; closed-form free motion
(eq. (1) with constant v, omega); energy balance with the paper's M(q); the
steady state of the friction law found by a root finder; exact linear
velocity growth under constant force without friction.
"""

import copy
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from conftest import slow_except

from navexp.sim.plant import Plant
from navexp.sim.plant_kernel import NUMBA_AVAILABLE, reduced_rhs, rk4_step_python
from navexp.sim.plant_params import DisturbanceParams, FrictionParams, MassChangeParams, RobotParams, disc_inertia_about_C
from navexp.sim.plant_matrix import constraint_matrix, full_matrix_rhs, inertia_matrix

NO_FRICTION = FrictionParams(viscous=0.0, mu=0.0)
NO_DISTURBANCE = DisturbanceParams(force_max=0.0, torque_max=0.0)
TIGHT = dict(method="DOP853", rtol=1e-12, atol=1e-14)


def qdot_from_eq1(th, v, w, d):
    """Eq. (1): q' = J(q) (v, omega)."""
    return np.array([v * math.cos(th) - d * w * math.sin(th), v * math.sin(th) + d * w * math.cos(th), w])


def torque_sequence(n, seed, scale=0.02):
    """Varied torques: slow sinusoids plus per-period noise (N m)."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    tr = scale * np.sin(0.05 * k) + 0.5 * scale * rng.standard_normal(n)
    tl = scale * np.cos(0.03 * k) + 0.5 * scale * rng.standard_normal(n)
    return list(zip(tr.tolist(), tl.tolist()))


def run_plant(plant, state0, torques, seed=0):
    plant.reset(state0, np.random.default_rng(seed))
    states, dist = [plant.state], []
    for tr, tl in torques:
        states.append(plant.step(tr, tl))
        dist.append(plant.disturbance)
    return np.array(states), dist


def full_reference(robot, friction, state0, torques, dist, T0, m=None, I=None):
    """Integrate the 6-D (q, q') system of eqs. (2)-(3) period by period."""
    x, y, th, v, w = state0
    z = np.r_[x, y, th, qdot_from_eq1(th, v, w, robot.d)]

    def f(t, z, tau, td):
        qdd, _ = full_matrix_rhs(z[:3], z[3:], tau, robot, friction, td, m=m, I=I)
        return np.r_[z[3:], qdd]

    zs = [z]
    for tau, td in zip(torques, dist):
        z = solve_ivp(f, (0.0, T0), z, args=(tau, td), **TIGHT).y[:, -1]
        zs.append(z)
    return np.array(zs)


def to_reduced(zs):
    """[x, y, th, x', y', th'] -> [x, y, th, v, omega] with v = x' cos + y' sin."""
    th = zs[:, 2]
    v = zs[:, 3] * np.cos(th) + zs[:, 4] * np.sin(th)
    return np.column_stack([zs[:, :3], v, zs[:, 5]])


CASES = [
    (RobotParams(), FrictionParams(), DisturbanceParams(force_max=0.05, torque_max=1e-3)),
    (
        RobotParams(m=0.75, I=0.0009, d=0.03, R=0.05, r=0.03),
        FrictionParams(viscous=0.3, mu=0.2, v_eps=3e-3),
        DisturbanceParams(force_max=0.02, torque_max=5e-4),
    ),
]


# --------------------------------------------------------------------------
# Paper's matrices and sign conventions
# --------------------------------------------------------------------------


def test_eq1_motion_satisfies_constraint_and_paper_lambda():
    rng = np.random.default_rng(1)
    rb = RobotParams()
    for _ in range(200):
        th, v, w = rng.uniform(-4, 4), rng.uniform(-0.5, 0.5), rng.uniform(-2, 2)
        q = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), th])
        qd = qdot_from_eq1(th, v, w, rb.d)
        # y' cos th - x' sin th - d th' = 0 (eq. (3) with the paper's A^T)
        assert abs(constraint_matrix(q, rb.d) @ qd).max() < 1e-15
        tau = rng.uniform(-0.05, 0.05, 2)
        td = (rng.uniform(-0.01, 0.01), rng.uniform(-1e-4, 1e-4))
        qdd, lam = full_matrix_rhs(q, qd, tau, rb, FrictionParams(), td)
        # paper: lambda = -m (x' cos th + y' sin th) th'
        lam_paper = -rb.m * (qd[0] * math.cos(th) + qd[1] * math.sin(th)) * qd[2]
        assert lam == pytest.approx(lam_paper, rel=1e-9, abs=1e-15)
        # kinetic energy 1/2 q'^T M q' equals the reduced-coordinate form
        ke = 0.5 * qd @ inertia_matrix(q, rb.m, rb.I, rb.d) @ qd
        assert ke == pytest.approx(0.5 * rb.m * v**2 + 0.5 * (rb.I - rb.m * rb.d**2) * w**2, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("robot,friction,dist", CASES)
def test_reduced_model_matches_full_matrix_form(robot, friction, dist):
    """Both models integrated by DOP853 at rtol 1e-12: same trajectory to 1e-9."""
    T0, n = 0.005, 200
    torques = torque_sequence(n, seed=4)
    state0 = (0.1, -0.2, 0.3, 0.1, 0.5)
    # disturbance sequence as the plant draws it
    _, dseq = run_plant(Plant(robot, friction, dist, T0=T0, substeps=64), state0, torques, seed=9)
    assert max(abs(a) for a, _ in dseq) > 0.5 * dist.force_max

    full = full_reference(robot, friction, state0, torques, dseq, T0)

    def fr(t, s, tau, td):
        return reduced_rhs(s, tau[0], tau[1], robot, friction, td)

    s = np.array(state0, float)
    red = [s]
    for tau, td in zip(torques, dseq):
        s = solve_ivp(fr, (0.0, T0), s, args=(tau, td), **TIGHT).y[:, -1]
        red.append(s)
    red = np.array(red)
    assert np.abs(to_reduced(full) - red).max() < 1e-9
    # the constraint stays satisfied along the full-form trajectory
    A_qd = [constraint_matrix(z[:3], robot.d) @ z[3:] for z in full]
    assert np.abs(A_qd).max() < 1e-10
    # the trajectory is not trivial
    assert np.ptp(red[:, 4]) > 0.5 and np.ptp(red[:, 3]) > 0.02


@pytest.mark.parametrize("case,coarse_substeps", slow_except("case,coarse_substeps", [(0, 4), (1, 16)],
                                                             lambda c: c[0] == 0))
def test_plant_rk4_matches_full_matrix_form(case, coarse_substeps):
    robot, friction, dist = CASES[case]
    T0, n = 0.005, 200
    torques = torque_sequence(n, seed=5)
    state0 = (0.0, 0.0, -1.0, 0.2, -0.3)
    fine, dseq = run_plant(Plant(robot, friction, dist, T0=T0, substeps=128), state0, torques, seed=2)
    ref = to_reduced(full_reference(robot, friction, state0, torques, dseq, T0))
    assert np.abs(fine - ref).max() < 1e-7
    # coarsest substeps the stability guard accepts (the default 4 for the
    # default parameters): pose of C within 20 um, heading within 1 mrad
    coarse, dseq4 = run_plant(Plant(robot, friction, dist, T0=T0, substeps=coarse_substeps), state0, torques, seed=2)
    assert dseq4 == dseq
    err = np.abs(coarse - ref).max(axis=0)
    assert err[0] < 2e-5 and err[1] < 2e-5 and err[2] < 1e-3


def test_rk4_is_fourth_order():
    """Halving h divides the error by ~16 (smooth friction, so no stiffness)."""
    robot, friction = RobotParams(), FrictionParams(v_eps=2e-2)
    dist = DisturbanceParams(force_max=0.02, torque_max=2e-4)
    torques = torque_sequence(60, seed=6)
    state0 = (0.0, 0.0, 0.5, 0.1, 1.0)
    runs = [run_plant(Plant(robot, friction, dist, substeps=sub), state0, torques, seed=1) for sub in (1, 2, 4)]
    ref = to_reduced(full_reference(robot, friction, state0, torques, runs[0][1], 0.005))
    e = [np.abs(s - ref)[:, 2:].max() for s, _ in runs]
    assert 10 < e[0] / e[1] < 25 and 10 < e[1] / e[2] < 25


@pytest.mark.skipif(not NUMBA_AVAILABLE, reason="numba not importable")
def test_numba_and_python_backends_agree():
    torques = torque_sequence(400, seed=7)
    state0 = (0.3, 0.1, 2.0, -0.1, 0.2)
    a, da = run_plant(Plant(backend="numba"), state0, torques, seed=3)
    b, db = run_plant(Plant(backend="python"), state0, torques, seed=3)
    assert da == db
    assert np.abs(a - b).max() < 1e-12


# --------------------------------------------------------------------------
# Free motion, energy, friction
# --------------------------------------------------------------------------


@pytest.mark.parametrize("v,w", [(0.25, 0.0), (0.2, 1.2), (0.0, -1.0), (-0.1, 0.7)])
def test_free_motion_is_eq1_integrated_analytically(v, w):
    robot = RobotParams()
    plant = Plant(robot, NO_FRICTION, NO_DISTURBANCE)
    x0, y0, th0 = 0.3, -0.4, 0.8
    plant.reset((x0, y0, th0, v, w), np.random.default_rng(0))
    d = robot.d
    for k in range(1, 801):
        x, y, th, vk, wk = plant.step(0.0, 0.0)
        t = k * plant.T0
        assert vk == v and wk == w  # exactly constant
        the = th0 + w * t
        if w == 0.0:  # straight line along the heading
            xe, ye = x0 + v * t * math.cos(th0), y0 + v * t * math.sin(th0)
        else:  # P on a circle of radius v/w, C = P + d (cos, sin)
            xe = x0 + v / w * (math.sin(the) - math.sin(th0)) + d * (math.cos(the) - math.cos(th0))
            ye = y0 - v / w * (math.cos(the) - math.cos(th0)) + d * (math.sin(the) - math.sin(th0))
        assert abs(x - xe) < 1e-11 and abs(y - ye) < 1e-11 and abs(th - the) < 1e-11
    if w != 0.0:
        # C stays on the circle of radius sqrt((v/w)^2 + d^2) about P's centre
        cx = x0 - v / w * math.sin(th0) - d * math.cos(th0)
        cy = y0 + v / w * math.cos(th0) - d * math.sin(th0)
        assert math.hypot(x - cx, y - cy) == pytest.approx(math.hypot(v / w, d), abs=1e-11)


@pytest.mark.parametrize("with_disturbance", [False, True])
def test_energy_balance_without_friction(with_disturbance):
    """Work of torques (and disturbance) = change of 1/2 q'^T M(q) q'."""
    robot = RobotParams()
    dist = DisturbanceParams(force_max=0.01, torque_max=1e-4) if with_disturbance else NO_DISTURBANCE
    plant = Plant(robot, NO_FRICTION, dist)
    torques = torque_sequence(600, seed=8, scale=0.004)
    states, dseq = run_plant(plant, (0.0, 0.0, 0.0, 0.05, 0.3), torques, seed=4)
    r, R, T0 = robot.r, robot.R, plant.T0

    def ke(s):
        qd = qdot_from_eq1(s[2], s[3], s[4], robot.d)
        return 0.5 * qd @ inertia_matrix(s[:3], robot.m, robot.I, robot.d) @ qd

    work = 0.0
    for k, ((tr, tl), (tdv, tdw)) in enumerate(zip(torques, dseq)):
        a, b = states[k], states[k + 1]
        # without friction the wheel speeds are linear in t over a period, so
        # the trapezoid gives the wheel rotation angles exactly
        phi_r = 0.5 * T0 * ((a[3] + R * a[4]) + (b[3] + R * b[4])) / r
        phi_l = 0.5 * T0 * ((a[3] - R * a[4]) + (b[3] - R * b[4])) / r
        work += tr * phi_r + tl * phi_l
        work += tdv * 0.5 * T0 * (a[3] + b[3]) + tdw * 0.5 * T0 * (a[4] + b[4])
    dke = ke(states[-1]) - ke(states[0])
    assert abs(dke) > 1e-4  # the torques did change the energy
    assert work == pytest.approx(dke, rel=1e-9, abs=1e-14)


def steady_wheel_speed(tau, m, robot, friction):
    """Root of tau / r = c v + (mu m g / 2) tanh(v / v_eps) (equal torques)."""
    f = lambda v: tau / robot.r - friction.viscous * v - 0.5 * friction.mu * m * friction.g * math.tanh(v / friction.v_eps)
    return brentq(f, -10.0, 10.0, xtol=1e-15)


def test_friction_steady_state_and_load_dependence():
    robot, friction = RobotParams(), FrictionParams()
    tau = 0.014  # N m per wheel: 0.35 N against Coulomb 0.245 N (0.368 N after the change)
    t_change = 6.0
    plant = Plant(robot, friction, NO_DISTURBANCE, MassChangeParams(time_s=t_change, m_new=0.75))
    plant.reset((0, 0, 0, 0, 0), np.random.default_rng(0))
    while plant.t < t_change - 1e-12:
        plant.step(tau, tau)
    v1 = steady_wheel_speed(tau, robot.m, robot, friction)
    assert plant.state[3] == pytest.approx(v1, abs=1e-9)
    assert abs(plant.state[4]) < 1e-12
    for _ in range(int(round(9.0 / plant.T0))):
        plant.step(tau, tau)
    v2 = steady_wheel_speed(tau, 0.75, robot, friction)
    assert plant.state[3] == pytest.approx(v2, abs=1e-9)
    assert v2 < v1 - 0.05  # the heavier robot is slowed by the larger Coulomb load


# --------------------------------------------------------------------------
# Mass change
# --------------------------------------------------------------------------


@pytest.mark.parametrize("scale_inertia", [True, False])
def test_mass_change_changes_mass_only_at_scheduled_time(scale_inertia):
    robot = RobotParams()
    robot_copy = copy.deepcopy(robot)
    friction, dist = FrictionParams(), DisturbanceParams()
    mc = MassChangeParams(time_s=0.5, m_new=0.75, scale_inertia=scale_inertia)
    # keeping I while m grows halves I - m d^2 and raises the Coulomb load:
    # the friction stiffness then needs more RK4 sub-steps than the default
    sub = 4 if scale_inertia else 8
    changed = Plant(robot, friction, dist, mc, substeps=sub)
    same = Plant(robot, friction, dist, substeps=sub)
    torques = torque_sequence(200, seed=10)
    changed.reset((0, 0, 0, 0.1, 0), np.random.default_rng(5))
    same.reset((0, 0, 0, 0.1, 0), np.random.default_rng(5))
    I_new = robot.I * 0.75 / robot.m if scale_inertia else robot.I
    for k, (tr, tl) in enumerate(torques):
        t_start = changed.t
        # m and I read before a step are the ones that step integrates with (what the episode logs)
        if t_start < 0.5:
            assert changed.m == robot.m and changed.I == robot.I
            assert not changed.mass_changed
        else:
            assert changed.m == 0.75 and changed.I == pytest.approx(I_new, rel=1e-15)
            assert changed.mass_changed
        a, b = changed.step(tr, tl), same.step(tr, tl)
        assert changed.disturbance == same.disturbance  # disturbance stream untouched
        if t_start < 0.5:
            assert a == b
    assert a != b  # the change had an effect on the motion
    assert same.m == robot.m and same.I == robot.I
    assert robot == robot_copy  # the parameter object (shared with controllers) is untouched
    changed.reset((0, 0, 0, 0, 0), np.random.default_rng(5))
    assert changed.m == robot.m and changed.I == robot.I


@pytest.mark.parametrize("scale_inertia", [True, False])
def test_mass_change_new_dynamics_without_friction(scale_inertia):
    """Constant torques, no friction: v and omega grow by F T0 / m exactly."""
    robot = RobotParams()
    mc = MassChangeParams(time_s=0.1, m_new=0.75, scale_inertia=scale_inertia)
    plant = Plant(robot, NO_FRICTION, NO_DISTURBANCE, mc)
    plant.reset((0, 0, 0, 0, 0), np.random.default_rng(0))
    tr, tl = 0.003, 0.001
    F, Mz = (tr + tl) / robot.r, robot.R * (tr - tl) / robot.r
    prev = plant.state
    for _ in range(40):
        t_start = plant.t
        s = plant.step(tr, tl)
        m = robot.m if t_start < 0.1 else 0.75
        I = robot.I if (t_start < 0.1 or not scale_inertia) else robot.I * 1.5
        assert s[3] - prev[3] == pytest.approx(F * plant.T0 / m, rel=1e-9)
        assert s[4] - prev[4] == pytest.approx(Mz * plant.T0 / (I - m * robot.d**2), rel=1e-9)
        prev = s


def test_mass_change_without_inertia_scaling_checks_reduced_inertia():
    with pytest.raises(ValueError, match=r"^substeps:"):
        Plant(mass_change=MassChangeParams(time_s=1.0, m_new=0.75, scale_inertia=False))
    with pytest.raises(ValueError, match=r"^m_new:"):
        Plant(mass_change=MassChangeParams(time_s=1.0, m_new=2.0, scale_inertia=False))
    Plant(mass_change=MassChangeParams(time_s=1.0, m_new=2.0, scale_inertia=True), substeps=8)


# --------------------------------------------------------------------------
# Disturbance
# --------------------------------------------------------------------------


def disturbance_sequence(seed, n=3000, block_size=1024, parent_draws=False, **kw):
    dp = DisturbanceParams(block_size=block_size, **kw)
    plant = Plant(RobotParams(), FrictionParams(), dp)
    rng = np.random.default_rng(seed)
    plant.reset((0, 0, 0, 0, 0), rng)
    out = []
    for _ in range(n):
        plant.step(0.0, 0.0)
        out.append(plant.disturbance)
        if parent_draws:
            rng.standard_normal(3)  # another consumer of the run's generator
    return np.array(out)


def test_disturbance_bounded_uniform_and_reproducible():
    fmax, tmax = 0.01, 1e-4
    a = disturbance_sequence(11, force_max=fmax, torque_max=tmax)
    assert np.all(np.abs(a[:, 0]) <= fmax) and np.all(np.abs(a[:, 1]) <= tmax)
    # uniform on [-max, max]: fills the range, mean 0, variance max^2 / 3
    assert a[:, 0].max() > 0.99 * fmax and a[:, 0].min() < -0.99 * fmax
    assert a[:, 1].max() > 0.99 * tmax and a[:, 1].min() < -0.99 * tmax
    n = len(a)
    assert abs(a[:, 0].mean()) < 4 * fmax / math.sqrt(3 * n)
    assert a[:, 0].var() == pytest.approx(fmax**2 / 3, rel=0.1)
    assert a[:, 1].var() == pytest.approx(tmax**2 / 3, rel=0.1)
    assert abs(np.corrcoef(a[:-1, 0], a[1:, 0])[0, 1]) < 0.1  # a new draw each period
    # reproducible from the seed, independent of block size and of other draws
    np.testing.assert_array_equal(a, disturbance_sequence(11, force_max=fmax, torque_max=tmax))
    np.testing.assert_array_equal(a, disturbance_sequence(11, block_size=7, force_max=fmax, torque_max=tmax))
    np.testing.assert_array_equal(a[:300], disturbance_sequence(11, block_size=1, n=300, force_max=fmax, torque_max=tmax))
    np.testing.assert_array_equal(a, disturbance_sequence(11, parent_draws=True, force_max=fmax, torque_max=tmax))
    b = disturbance_sequence(12, force_max=fmax, torque_max=tmax)
    assert np.mean(a == b) < 0.01


def test_disturbance_is_held_over_the_period_and_applied():
    """Without friction, v grows by (F + tau_d,v) T0 / m in each period exactly."""
    robot = RobotParams()
    plant = Plant(robot, NO_FRICTION, DisturbanceParams(force_max=0.05, torque_max=5e-4))
    plant.reset((0, 0, 0, 0, 0), np.random.default_rng(2))
    I_red = robot.I - robot.m * robot.d**2
    prev = plant.state
    for _ in range(100):
        s = plant.step(0.001, 0.002)
        tdv, tdw = plant.disturbance
        assert s[3] - prev[3] == pytest.approx((0.003 / robot.r + tdv) * plant.T0 / robot.m, rel=1e-9, abs=1e-15)
        assert s[4] - prev[4] == pytest.approx((robot.R * -0.001 / robot.r + tdw) * plant.T0 / I_red, rel=1e-9, abs=1e-15)
        prev = s


# --------------------------------------------------------------------------
# Parameters and the RK4 stability guard
# --------------------------------------------------------------------------


def test_parameter_defaults_and_validation():
    rb = RobotParams()
    assert rb.I == pytest.approx(disc_inertia_about_C(rb.m, rb.d, 0.04), rel=1e-12)
    rb.validate()
    with pytest.raises(ValueError, match=r"^I: must exceed m\*d\^2 = 0.0002, got 0.0001$"):
        RobotParams(I=0.0001).validate()
    for name in ("m", "R", "d", "r", "radius", "v_max", "omega_max"):
        with pytest.raises(ValueError, match=rf"^{name}: must be positive"):
            RobotParams(**{name: -1.0}).validate()
    with pytest.raises(ValueError, match=r"^mu:"):
        FrictionParams(mu=-0.1).validate()
    with pytest.raises(ValueError, match=r"^v_eps:"):
        FrictionParams(v_eps=0.0).validate()
    with pytest.raises(ValueError, match=r"^force_max:"):
        DisturbanceParams(force_max=-1.0).validate()
    with pytest.raises(ValueError, match=r"^time_s:"):
        MassChangeParams(time_s=-1.0).validate()
    with pytest.raises(ValueError, match=r"^substeps:"):
        Plant(substeps=0)
    with pytest.raises(RuntimeError):
        Plant().step(0.0, 0.0)


def test_rk4_stability_guard_is_where_rk4_diverges():
    """The guard rejects h*lambda > 2.5; RK4 really diverges beyond 2.785."""
    friction = FrictionParams(v_eps=1e-4)
    with pytest.raises(ValueError, match=r"^substeps: .*use substeps >= (\d+)"):
        Plant(friction=friction, substeps=4)
    plant = Plant(friction=friction, substeps=40)
    rb = plant.robot
    lam = plant.stiffness(rb.m, rb.I)
    fc = 0.5 * friction.mu * rb.m * friction.g

    def final_speed(h_lambda):
        h = h_lambda / lam
        s = rk4_step_python(0, 0, 0, 0.0, 1e-6, 0.0, 0.0, 0.0, 0.0, rb.m, rb.I - rb.m * rb.d**2,
                            rb.R, rb.r, rb.d, friction.viscous, fc, friction.v_eps, h, 200)
        return abs(s[4])

    assert final_speed(2.4) < 1e-9  # the rest state is attracting: decays
    # beyond the RK4 limit the rest state is unstable: the perturbation grows
    # into a spurious oscillation (bounded only by the tanh saturation)
    assert final_speed(3.2) > 100 * 1e-6


# --------------------------------------------------------------------------
# Convergence in the step where a wheel speed crosses zero (navexp issue 11)
# --------------------------------------------------------------------------


def _ringing_torques(n, seed):
    """Torques like the velocity loop's ringing in avoid mode: the wheels reverse every few periods."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    diff = 0.3 * np.sign(np.sin(0.9 * k + 0.3)) * (0.5 + 0.5 * rng.random(n))
    common = 0.05 * np.sin(0.02 * k) + 0.02 * rng.standard_normal(n)
    return list(zip((common + diff).tolist(), (common - diff).tolist()))


def _reduced_reference(robot, friction, state0, torques, dist, T0):
    """The reduced model integrated period by period by scipy (rtol 1e-10): the yardstick."""
    s = np.array(state0, float)
    out = [s]
    for (tr, tl), td in zip(torques, dist):
        s = solve_ivp(lambda t, z: reduced_rhs(z, tr, tl, robot, friction, td), (0.0, T0), s,
                      method="DOP853", rtol=1e-10, atol=1e-13).y[:, -1]
        out.append(s)
    return np.array(out)


def test_refined_substeps_converge_where_wheels_cross_zero():
    robot, friction, dist = RobotParams(), FrictionParams(), DisturbanceParams()
    torques = _ringing_torques(300, seed=4)
    state0 = (0.0, 0.0, 0.2, 0.0, 0.0)
    runs = {rf: run_plant(Plant(robot, friction, dist, substeps=4, refine=rf), state0, torques, seed=3)
            for rf in (1, 32, 64)}
    red, dseq = runs[1][0], runs[1][1]
    vr, vl = red[:, 3] + robot.R * red[:, 4], red[:, 3] - robot.R * red[:, 4]
    crossings = np.count_nonzero(np.diff(np.sign(vr)) != 0) + np.count_nonzero(np.diff(np.sign(vl)) != 0)
    assert crossings > 40  # a stiff segment: the wheels reverse again and again
    ref = _reduced_reference(robot, friction, state0, torques, dseq, 0.005)
    err = {rf: np.abs(s - ref).max(axis=0) for rf, (s, _) in runs.items()}
    pos = {rf: np.hypot(*(runs[rf][0][:, :2] - ref[:, :2]).T).max() for rf in runs}
    # refined: C within 1 um and θ within 1e-6 rad of the exact solution after 1.5 s of reversals
    assert pos[64] < 1e-6 and err[64][2] < 1e-6 and err[64][4] < 1e-5
    # the plain fixed step is far off on the same torques (the defect the refinement removes)...
    assert pos[1] > 20 * pos[64] and err[1][4] > 20 * err[64][4]
    # ...and halving the refined step moves the result by less than the 1 mm / 1e-3 rad budget by far
    assert pos[32] < 1e-5 and err[32][2] < 1e-4


def test_tanh_is_exactly_one_where_the_kernel_skips_it():
    """The kernel takes tanh(a) = ±1 without the call from |a| >= TANH_ONE: libm's tanh (what Python's
    math.tanh and the compiled kernel call) must give exactly ±1 there, checked on a dense sweep from the
    threshold, a geometric one to the largest floats, and inf (NaN stays NaN). The threshold sits above
    where tanh first rounds to 1 (~19.06, 2 e^(-2a) under half an ulp of 1), so no value changes."""
    from navexp.sim.plant_kernel import TANH_ONE

    a = np.concatenate([np.linspace(TANH_ONE, TANH_ONE + 10.0, 200_001), np.geomspace(TANH_ONE, 1e308, 20_001),
                        [np.nextafter(TANH_ONE, np.inf), np.inf]])
    py = np.array([math.tanh(x) for x in a])
    pyn = np.array([math.tanh(-x) for x in a])
    assert np.all(py == 1.0) and np.all(pyn == -1.0)
    assert math.tanh(18.0) < 1.0 and math.tanh(19.5) == 1.0  # the rounding to 1 starts below TANH_ONE
    if NUMBA_AVAILABLE:
        import numba

        @numba.njit
        def tanh_all(x):
            out = np.empty_like(x)
            for i in range(x.shape[0]):
                out[i] = math.tanh(x[i])
            return out

        assert np.all(tanh_all(a) == 1.0) and np.all(tanh_all(-a) == -1.0)
        assert np.isnan(tanh_all(np.array([np.nan]))[0])
