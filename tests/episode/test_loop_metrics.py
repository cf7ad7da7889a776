"""Velocity-loop metrics (navexp issue 11): chatter share and tracking errors in the reference frame,
checked against signals built by hand, whose answer follows from the definition."""
import math

import numpy as np
import pytest

from navexp.episode.loop import STATE_DTYPE
from navexp.episode.metrics import CHATTER_DOMEGA, CHATTER_RUN, chatter_mask, loop_metrics


def _omega_from_increments(dw):
    return np.concatenate([[0.0], np.cumsum(dw)])


def _alternating(n, size=2.0, start_sign=1.0):
    return start_sign * size * (-1.0) ** np.arange(n)


@pytest.mark.parametrize("n,expect", [(CHATTER_RUN, True), (CHATTER_RUN - 1, False), (3 * CHATTER_RUN, True)])
def test_chatter_needs_a_run_of_alternating_large_increments(n, expect):
    dw = np.concatenate([np.full(10, 0.01), _alternating(n), np.full(10, 0.01)])
    m = chatter_mask(_omega_from_increments(dw))
    assert m.shape == dw.shape
    assert m[10:10 + n].all() == expect and not m[:10].any() and not m[10 + n:].any()


def test_a_small_or_same_sign_increment_splits_a_run():
    half = CHATTER_RUN // 2 + 2  # two halves, each shorter than a run, together longer
    small = np.concatenate([_alternating(half), [0.9 * CHATTER_DOMEGA], _alternating(half)])
    assert not chatter_mask(_omega_from_increments(small)).any()
    a = _alternating(half)
    same = np.concatenate([a, [a[-1]], -_alternating(half, start_sign=-a[-1] / abs(a[-1]))])
    assert np.sign(same[half]) == np.sign(same[half - 1])  # the same sign twice in a row at the join
    assert not chatter_mask(_omega_from_increments(same)).any()
    # the same increments without the break are one run
    assert chatter_mask(_omega_from_increments(_alternating(2 * half))).all()


def test_a_fast_monotone_turn_is_not_chatter():
    assert not chatter_mask(_omega_from_increments(np.full(200, 5.0))).any()


def _trace(n, T0=0.005):
    tr = np.zeros(n, dtype=STATE_DTYPE)
    tr["t"] = np.arange(n) * T0
    return tr


def test_loop_metrics_share_and_errors_in_the_reference_frame():
    T0, n = 0.005, 2000
    tr = _trace(n, T0)
    th = 0.3  # reference heading
    tr["theta_ref"] = th
    # robot behind the reference by 2 mm along θ_ref and 1 mm to its left... except during a detour
    along, lateral = 0.002, -0.001
    tr["x_ref"], tr["y_ref"] = 1.0, 1.0
    tr["x"] = 1.0 - along * math.cos(th) + lateral * math.sin(th)
    tr["y"] = 1.0 - along * math.sin(th) - lateral * math.cos(th)
    tr["mode"][400:600] = 1  # avoid; hand-back at step 600: steps 600..999 are excluded (2 s)
    tr["x"][600:1000] += 0.5  # a large error inside the excluded window must not count
    tr["omega"] = 0.0
    tr["omega"][1500:1510] = 2.0  # 10 tracking steps above ω_max
    chat = _alternating(40, 3.0)
    tr["omega"][100:141] = np.concatenate([[0.0], np.cumsum(chat)])  # 40 chatter increments (avoid? no: track)
    m = loop_metrics(tr, np.array([1.0, 1.0, th, 0.0, 0.0]), T0, 1.57)
    assert m["track_rms_along_error_m"] == pytest.approx(along, rel=1e-12)
    assert m["track_max_along_error_m"] == pytest.approx(along, rel=1e-12)
    assert m["track_rms_lateral_error_m"] == pytest.approx(abs(lateral), rel=1e-12)
    n_track = n - 200
    assert m["track_omega_over_share"] == pytest.approx((10 + np.count_nonzero(np.abs(tr["omega"][100:141]) > 1.57))
                                                         / n_track)
    # increments 100..139 are chatter; the ones into and out of the 2.0 plateau are single
    assert m["chatter_share"] == pytest.approx(40 / n)
    assert m["max_abs_omega_radps"] == pytest.approx(np.abs(tr["omega"]).max())
