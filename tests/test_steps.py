"""The parts of one controller period (navexp.steps), each alone against hand-worked cases."""
import math

import pytest

from navexp.metrics import MODE_AVOID, MODE_TRACK
from navexp.steps import ModeSwitch, Targets, bound_torques
from navexp.tracker.kinematics import TrackerConf


class FakeRef:
    def __init__(self):
        self.calls = []

    def index(self, k):
        return 100 + k

    def rule1(self, *a):
        self.calls.append(a)


CLEAR, SEEN = [0.0] * 5, [0.0, 0.3, 0.0, 0.0, 0.0]


def run(switch, readings):
    return [switch(k, S, 1.0 + k, 2.0) for k, S in enumerate(readings)]


def test_switch_avoids_while_seen_then_holds_and_applies_rule1_once():
    ref = FakeRef()
    sw = ModeSwitch(True, False, hold_steps=2, rule1=True, rule1_look=50, ref=ref)
    modes = run(sw, [CLEAR, SEEN, SEEN, CLEAR, CLEAR, CLEAR, CLEAR])
    A, T = MODE_AVOID, MODE_TRACK
    assert modes == [T, A, A, A, T, T, T]  # seen at k = 1, 2; held for 2 periods after k = 2 (k = 3)
    assert ref.calls == [(4, 5.0, 2.0, 101, 50)]  # back to tracking at k = 4; the detour began at index(1)


def test_switch_without_hold_rule1_or_avoider():
    ref = FakeRef()
    assert run(ModeSwitch(True, False, 0, False, 50, ref), [SEEN, CLEAR]) == [MODE_AVOID, MODE_TRACK]
    assert ref.calls == []  # rule1 off
    assert run(ModeSwitch(False, False, 0, True, 50, ref), [SEEN, SEEN]) == [MODE_TRACK, MODE_TRACK]
    assert run(ModeSwitch(True, True, 0, False, 50, ref), [CLEAR, CLEAR]) == [MODE_AVOID, MODE_AVOID]


class FakeAvoider:
    def __init__(self, wheels):
        self.wheels, self.decays = wheels, 0

    def step(self, S, G, dt):
        return self.wheels

    def update_amygdala(self, S, dt, vmg=None):
        self.decays += 1


R, T0 = 0.036, 0.005


def test_track_mode_is_kanayama_then_limiter():
    tc = TrackerConf()
    t = Targets(tc, None, R, T0, no_reverse=False)
    assert t(MODE_TRACK, CLEAR, CLEAR, 0.0, 0.0, 0.0, 0.25, 0.1) == (0.25, 0.1)  # no error: the reference's
    v_t, w_t = t(MODE_TRACK, CLEAR, CLEAR, 0.01, 0.0, 0.0, 0.25, 0.0)
    assert math.isclose(v_t, 0.25 + tc.k1 * 0.01) and w_t == 0.0  # eq. (17): v_r cos e3 + k1 e1
    assert t(MODE_TRACK, CLEAR, CLEAR, 0.0, 1.0, 0.0, 0.25, 0.0) == (0.25, tc.omega_lim)  # ω bounded
    back = Targets(tc, FakeAvoider((0, 0)), R, T0, no_reverse=True)
    assert back(MODE_TRACK, CLEAR, CLEAR, -0.1, 0.0, 0.0, 0.25, 0.0)[0] == 0.0  # never backs up blind
    assert back.avoider.decays == 1  # the amygdala decays while tracking


@pytest.mark.parametrize("bound,expect", [("none", (0.5, 0.3 / (2 * R))), ("v", (0.4, 0.3 / (2 * R))),
                                          ("both", (0.4, 1.57))])
def test_avoid_mode_turns_the_wheel_commands_into_targets_bounded_as_configured(bound, expect):
    tc = TrackerConf(limit_in_avoid=bound)
    t = Targets(tc, FakeAvoider((0.65, 0.35)), R, T0, no_reverse=True)
    v_t, w_t = t(MODE_AVOID, SEEN, CLEAR, 0.0, 0.0, 0.0, 0.25, 0.0)
    assert math.isclose(v_t, expect[0]) and math.isclose(w_t, expect[1])


def test_bound_torques():
    assert bound_torques(0.3, -0.7, None) == (0.3, -0.7)
    assert bound_torques(0.3, -0.7, 0.5) == (0.3, -0.5)
