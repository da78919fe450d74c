"""tvharness.timing: the lag between the wheel log and the gyro, and when it cannot be known."""
import numpy as np
import pytest

from tvharness.timing import MIN_DV_STD, estimate_lag


def _signals(lag, T=60.0, seed=0, drift=0.0, noise=0.02):
    """A wheel log at 6.5 Hz (a random steering signal) and a 100 Hz gyro following it
    ``lag`` seconds later (plus ``drift`` * t: clocks that run at different rates)."""
    rng = np.random.default_rng(seed)
    tw = np.arange(0, T, 1 / 6.5)
    knots = np.arange(0, T + 3, 1.5)
    dv = np.interp(tw, knots, rng.uniform(-0.3, 0.3, len(knots)))
    tg = np.arange(0, T, 0.01)
    gz = np.interp(tg - lag - drift * tg, tw, dv) / 0.9 + rng.normal(0, noise, len(tg))
    return tw, dv, tg, gz


@pytest.mark.parametrize("lag", [-1.16, -0.3, 0.0, 0.19, 1.03])
def test_a_known_lag_is_found(lag):
    est = estimate_lag(*_signals(lag))
    assert est.identifiable, est.reason
    assert abs(est.lag - lag) < 0.02, est
    assert est.correlation > 0.9 and est.drift is not None and abs(est.drift) < 0.05
    assert not est.notes


def test_a_straight_run_or_a_steady_turn_is_not_identifiable():
    tw = np.arange(0, 60, 1 / 6.5)
    tg = np.arange(0, 60, 0.01)
    rng = np.random.default_rng(1)
    for dv in (np.zeros_like(tw), np.full_like(tw, 0.12)):
        est = estimate_lag(tw, dv, tg, rng.normal(0, 0.03, len(tg)))
        assert not est.identifiable and est.lag is None
        assert "hardly varies" in est.reason
    assert MIN_DV_STD > 0


def test_a_gyro_unrelated_to_the_wheels_is_not_identifiable():
    tw, dv, tg, _ = _signals(0.0)
    est = estimate_lag(tw, dv, tg, np.random.default_rng(2).normal(0, 0.1, len(tg)))
    assert not est.identifiable and "correlation peaks at only" in est.reason


def test_a_lag_beyond_the_search_range_is_not_taken_for_one_inside():
    est = estimate_lag(*_signals(3.0), max_lag=2.0)
    assert not est.identifiable, est


def test_drifting_clocks_are_noted():
    est = estimate_lag(*_signals(0.0, T=120.0, drift=0.01))   # 1.2 s apart at the end
    assert est.identifiable
    assert est.drift is not None and est.drift > 0.4
    assert any("drift" in n for n in est.notes)


def test_logs_that_barely_overlap_are_not_identifiable():
    tw, dv, tg, gz = _signals(0.0, T=3.0)
    est = estimate_lag(tw, dv, tg, gz)
    assert not est.identifiable and "overlap" in est.reason
