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


# --- time maps: drifting clocks ---------------------------------------------

from tvharness.timing import TimeMap, check_time_map, estimate_time_map  # noqa: E402


@pytest.mark.parametrize("lag,drift", [(0.2, 0.0), (-0.3, 0.01), (0.5, -0.008)])
def test_a_drifting_clock_is_mapped_and_the_map_aligns_it(lag, drift):
    """The gyro follows the wheel log by lag + drift * t: the map's offset at each knot is
    that lag (the windows' centres), and the mapped wheel log correlates with the gyro
    better than any single offset aligns it."""
    tw, dv, tg, gz = _signals(lag, T=150.0, drift=drift, seed=3)
    m = estimate_time_map(tw, dv, tg, gz)
    assert len(m.knots) >= 10, m.how
    for t, off in m.knots:
        # the knot at window centre t: the gyro at t + lag + drift t follows dv(t)
        assert abs(off - (lag + drift * t) / (1 - drift)) < 0.05, (t, off)
    assert abs(m.drift - drift * (m.knots[-1][0] - m.knots[0][0])) < 0.1
    one = estimate_lag(tw, dv, tg, gz)
    err_map = np.abs(m.offset(tw) - (lag + drift * tw))
    err_one = np.abs((one.lag if one.identifiable else 0.0) - (lag + drift * tw))
    assert err_map.max() < 0.1 and (drift == 0.0 or err_map.mean() < 0.5 * err_one.mean())


def test_a_run_with_nothing_to_lock_on_gets_no_map():
    tw = np.arange(0, 80, 1 / 6.5)
    tg = np.arange(0, 80, 0.01)
    m = estimate_time_map(tw, np.full_like(tw, 0.12), tg, np.random.default_rng(4).normal(0, 0.03, len(tg)))
    assert m.knots == [] and "not identifiable" in m.how
    assert np.all(m.apply(tw) == tw)


def test_a_short_run_gets_one_offset():
    tw, dv, tg, gz = _signals(0.25, T=30.0, seed=5)
    m = estimate_time_map(tw, dv, tg, gz)
    assert 1 <= len(m.knots) <= 5, m.knots      # 30 s: two or three 20-s windows at most, and the ends
    assert all(abs(off - 0.25) < 0.03 for _, off in m.knots)


def test_a_false_peak_is_not_a_knot():
    """One window whose lag is 1 s off its neighbours (a false peak) is dropped."""
    wins = [(10.0 + 5 * i, 0.2, 0.9) for i in range(8)]
    wins[4] = (30.0, 1.2, 0.6)
    from tvharness.timing import MAP_OUTLIER_S
    m = TimeMap([])
    knots = [k for k in estimate_time_map.__globals__["_robust_knots"](wins)]
    assert all(abs(o - 0.2) <= MAP_OUTLIER_S for _, o in knots) and len(knots) == 7
    assert m.constant == 0.0


@pytest.mark.parametrize("knots,why", [
    ([], "non-empty"), ("x", "non-empty"), ([[0, 1, 2]], "pair"), ([[0, float("nan")]], "finite"),
    ([[10, 0.1], [5, 0.2]], "does not follow"), ([[0, 0.0], [1, -2.0]], "backwards"),
    ([[0, 50.0]], "as long as the log"), ([[True, 0.1]], "pair")])
def test_bad_time_maps_are_refused_with_a_reason(knots, why):
    assert why in check_time_map(knots, span=40.0)


def test_a_valid_time_map_passes_and_interpolates():
    assert check_time_map([[0, 0.1], [10, -0.1]], span=40.0) is None
    m = TimeMap([(0.0, 0.1), (10.0, -0.1)])
    assert np.allclose(m.offset([-5, 0, 5, 10, 20]), [0.1, 0.1, 0.0, -0.1, -0.1])
    assert m.constant is None and abs(m.drift + 0.2) < 1e-12
