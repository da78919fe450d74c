import numpy as np
import pytest

from tvharness.metrics import check_thresholds, point_to_polyline, rmse, signal_metrics, trajectory_metrics, wrap


def test_eq17_and_position_metrics_on_known_arrays():
    Xm = np.array([0.0, 1.0, 2.0, 3.0])
    Ym = np.array([0.0, 0.0, 0.0, 0.0])
    Xs = np.array([0.0, 1.0, 2.0, 4.0])
    Ys = np.array([0.0, 0.3, -0.4, 0.0])
    m = trajectory_metrics(Xm, Ym, Xs, Ys)
    assert m["rmse_Y"] == pytest.approx(np.sqrt((0.09 + 0.16) / 4))
    assert m["rmse_X"] == pytest.approx(0.5)
    assert m["rmse_pos"] == pytest.approx(np.sqrt((0.09 + 0.16 + 1.0) / 4))
    assert m["final_error"] == pytest.approx(1.0)
    assert m["max_lateral"] == pytest.approx(0.4)
    # cross-track: distances of model points to the measured segment [0,3] on the x axis
    d = np.array([0.0, 0.3, 0.4, 1.0])
    assert m["cross_track_rms"] == pytest.approx(np.sqrt(np.mean(d ** 2)))
    assert m["cross_track_max"] == pytest.approx(1.0)
    assert "rmse_psi" not in m


def test_cross_track_is_time_free():
    # the same circle traversed at a different speed: large time-based error, ~0 cross-track
    th = np.linspace(0, np.pi, 400)
    Xm, Ym = np.cos(th), np.sin(th)
    th2 = np.pi * (np.linspace(0, 1, 400) ** 2)
    Xs, Ys = np.cos(th2), np.sin(th2)
    m = trajectory_metrics(Xm, Ym, Xs, Ys)
    assert m["rmse_pos"] > 0.3
    assert m["cross_track_max"] < 1e-4


def test_point_to_polyline_projection_and_endpoints():
    d = point_to_polyline([0.5, -1.0, 3.0, 1.0], [1.0, 0.0, 4.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 2.0])
    np.testing.assert_allclose(d, [0.5, 1.0, np.hypot(2, 2), 0.0])  # (0.5,1) is 0.5 from x=1


def test_heading_wraps():
    assert wrap(np.array([3 * np.pi / 2]))[0] == pytest.approx(-np.pi / 2)
    m = trajectory_metrics([0, 1], [0, 0], [0, 1], [0, 0], psi_m=[np.pi - 0.1, 0], psi_s=[-np.pi + 0.1, 0])
    assert m["rmse_psi"] == pytest.approx(np.sqrt(0.04 / 2))


def test_signal_metrics_and_thresholds():
    s = signal_metrics(np.array([0.1, 0.1]), np.array([0.0, 0.0]), ax_m=np.array([1.0, -1.0]), ax_s=np.zeros(2))
    assert s == {"rmse_yaw_rate": pytest.approx(0.1), "rmse_ax": pytest.approx(1.0)}
    v = check_thresholds({"rmse_Y": 0.05, "final_error": 0.1}, {"rmse_Y": 0.04, "final_error": 0.2, "rmse_psi": 1})
    assert [x["metric"] for x in v] == ["rmse_Y", "rmse_psi"]
    assert v[0]["excess"] == pytest.approx(0.01) and v[1]["value"] is None
    assert rmse([1, 2], [1, 2]) == 0.0


def test_unwrapped_heading_error_counts_an_extra_revolution():
    """The model turns three times, the measurement (a heading log wrapped to (-pi, pi])
    twice: the wrapped error hides the extra turn, the unwrapped one shows it."""
    t = np.linspace(0, 10, 2001)
    psi_s = 2 * np.pi * 3 * t / 10
    psi_m = wrap(2 * np.pi * 2 * t / 10)
    X = np.cos(t)
    m = trajectory_metrics(X, X, X, X, psi_m=psi_m, psi_s=psi_s)
    # e = -2 pi t / 10: RMS 2 pi / sqrt(3); wrapped: a sawtooth of amplitude pi, RMS pi / sqrt(3)
    assert m["rmse_psi_unwrapped"] == pytest.approx(2 * np.pi / np.sqrt(3), rel=1e-3)
    assert m["rmse_psi"] == pytest.approx(np.pi / np.sqrt(3), rel=1e-2)
    # the same heading, logged wrapped and counting from another turn: no error at all
    m = trajectory_metrics(X, X, X, X, psi_m=wrap(psi_s) + 4 * np.pi, psi_s=psi_s)
    assert m["rmse_psi_unwrapped"] < 1e-9 and m["rmse_psi"] < 1e-9
