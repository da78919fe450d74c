"""The stiffness table of docs/model.md ("Stiffness and explicit solvers", tests/stiffness.py
prints it) against the closed forms of the model's stiff elements: the stiction band's
sticking rates, lateral law 1's shear stiffness at stopped tracks, the traction's slope at
zero slip; and the explicit-Euler limits they imply (issue 17 item 4)."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import stiffness  # noqa: E402

# Table 1 and the options' start values
MU_X, MU_Y, G, M, L, I_Z, V_EPS, R_EPS, K, K_Y = 0.2, 0.55, 9.81, 1.7, 0.1425, 0.0345, 0.01, 0.01, 0.006, 0.006
A, C, PHI = 0.0068, 0.6895, 0.5934


@pytest.fixture(scope="module")
def rows(fmu_path):
    return {(name, law): (lam, h) for name, law, lam, h, _ in stiffness.table(fmu_path)}


def test_at_rest_the_stiction_band_and_the_lateral_shear_are_the_fastest(rows):
    lam0, h0 = rows[("at rest, tracks stopped", 0)]
    # Law 0: the three sticking rates, -f/(eps m) (u, v) and -M_r/(eps I) (r).
    expected = [-MU_Y * M * G * L / (I_Z * R_EPS), -2 * MU_Y * G / V_EPS, -MU_X * G / V_EPS]
    assert [z.real for z in lam0] == pytest.approx(expected, rel=1e-9)
    assert h0 == pytest.approx(2 / (MU_Y * M * G * L / (I_Z * R_EPS)), rel=1e-9)
    lam1, h1 = rows[("at rest, tracks stopped", 1)]
    # Law 1: the lateral shear stiffness at a stopped track, 4 f_y l^2 / (m v_eps K_y).
    assert lam1[0].real == pytest.approx(-2 * MU_Y * G * L / (V_EPS * K_Y), rel=1e-9)
    assert min(abs(z.real + MU_X * G / V_EPS) for z in lam1) < 1e-9
    assert h1 < 1e-4


def test_creeping_to_rest_the_traction_slope_at_zero_slip(rows):
    f_max = A * (C + M * G / A * math.tan(PHI))
    slope = f_max * (2 * L / K) / (V_EPS * M)  # both tracks, s'(0) = 1/2 of the shear factor
    lam, h = rows[("creeping to rest, u = 1e-4 m/s, tracks stopped", 0)]
    assert -slope < lam[0].real < -0.7 * slope
    assert h < 1e-4


def test_explicit_euler_at_10_ms_is_unstable_wherever_the_vehicle_moves(rows):
    # The checker's h = 10 ms: stable only once at rest on a stopped u (sticking, 2/196 s),
    # not while braking, driving or turning.
    for (name, law), (lam, h) in rows.items():
        if name.startswith("Husky pivot") and law == 1:
            # u sticking at u = 0 (up to the coupling terms v r of the pivot)
            assert h == pytest.approx(2 / (MU_X * G / V_EPS), rel=1e-3)
        else:
            assert h < 2e-3, (name, law, h)
