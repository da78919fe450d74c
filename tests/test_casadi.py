"""CasADi loads the FMU (issue 11 item 5): `casadi.DaeBuilder` reads the
modelDescription.xml, loads the Model Exchange binary, and builds the ODE
right-hand side and its Jacobians from fmi2GetReal/fmi2SetReal and
fmi2GetDirectionalDerivative (providesDirectionalDerivative="true"; its
Jacobian sparsity comes from <ModelStructure>'s dependencies).

CasADi initializes the instance, runs one event iteration and then stays in
continuous-time mode, evaluating at whatever point it is given: so it needs
`mode_selection = 1` (the stiction modes chosen at every evaluation, the
right-hand side piecewise smooth). The values must equal the FMU's own,
obtained the FMI way (set the point, event mode, fmi2NewDiscreteStates,
continuous-time mode) through fmpy's low-level API with the default
`mode_selection = 0`, and CasADi's own check of the derivatives against
finite differences must find nothing. About 2 s.
"""

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

STATES = ["X", "Y", "psi", "vx", "vy", "yaw_rate"]
INPUTS = ["omega_L", "omega_R"]

# Operating points (x, u): straight driving, turning (sliding yaw), slow
# (sticking lateral), reversing, pivoting; inside the validated envelope.
POINTS = [
    ([0.0, 0.0, 0.0, 0.228, 0.0, 0.0], [4.0, 4.0]),
    ([0.1, 0.2, 0.3, 0.2, 0.01, 0.3], [4.0, 2.0]),
    ([1.0, -0.5, -2.0, 0.07, 0.0, -0.21], [2.0, 4.0]),
    ([0.0, 0.0, 1.0, 0.005, 0.002, 0.004], [0.5, 0.4]),
    ([0.3, 0.1, 3.0, -0.15, 0.03, 0.5], [-4.0, -3.0]),
    ([0.0, 0.0, 0.0, 0.0, 0.0, 0.8], [-10.0, 10.0]),
]


@pytest.fixture(scope="module")
def dae_dir(unzipdir):
    return unzipdir


def casadi_functions(dae_dir, lateral_law, tmp_path):
    dae = casadi.DaeBuilder("tv", dae_dir)
    assert dae.provides_directional_derivative()
    assert list(dae.x()) == STATES and list(dae.u()) == INPUTS
    dae.set("mode_selection", 1)
    dae.set("lateral_law", lateral_law)
    f = dae.create("f", ["x", "u"], ["ode"])
    log = tmp_path / f"validate_{lateral_law}.txt"
    opts = {"validate_forward": True, "validate_ad_file": str(log), "reltol": 1e-5, "abstol": 1e-6}
    fv = dae.create("fv", ["x", "u"], ["ode"], opts)
    jac = f.factory("J", ["x", "u"], ["ode", "jac:ode:x", "jac:ode:u"])
    jac_v = fv.factory("Jv", ["x", "u"], ["jac:ode:x", "jac:ode:u"])
    return jac, jac_v, log


class FmuPoint:
    """The FMU's own values through fmpy's FMU2Model: ME instance, the point
    set in continuous-time mode, the modes chosen in event mode."""

    def __init__(self, model_description, unzipdir, lateral_law):
        from fmpy.fmi2 import FMU2Model

        self.vr = {v.name: v.valueReference for v in model_description.modelVariables}
        self.m = FMU2Model(guid=model_description.guid, unzipDirectory=unzipdir,
                           modelIdentifier="TrackedVehicle", instanceName="casadi-ref")
        self.m.instantiate()
        self.m.setInteger([self.vr["lateral_law"]], [lateral_law])
        self.m.setupExperiment(startTime=0.0)
        self.m.enterInitializationMode()
        self.m.exitInitializationMode()
        self.m.newDiscreteStates()
        self.m.enterContinuousTimeMode()

    def at(self, x, u):
        from fmpy.fmi2 import fmi2Real

        m, vr = self.m, self.vr
        m.setReal([vr[n] for n in INPUTS], u)
        xs = (fmi2Real * 6)(*x)
        m.fmi2SetContinuousStates(m.component, xs, 6)
        m.enterEventMode()
        m.newDiscreteStates()
        m.enterContinuousTimeMode()
        dx = (fmi2Real * 6)()
        m.fmi2GetDerivatives(m.component, dx, 6)
        ders = [vr[f"der({s})"] for s in STATES]
        knowns = [vr[n] for n in STATES + INPUTS]
        cols = [m.getDirectionalDerivative(ders, knowns, list(np.eye(8)[j])) for j in range(8)]
        J = np.array(cols).T
        return np.array(dx[:]), J[:, :6], J[:, 6:]

    def close(self):
        self.m.terminate()
        self.m.freeInstance()


@pytest.mark.parametrize("lateral_law", [0, 1])
def test_casadi_daebuilder_ode_and_jacobians_match_the_fmu(model_description, unzipdir, lateral_law, tmp_path):
    jac, jac_v, log = casadi_functions(unzipdir, lateral_law, tmp_path)
    ref = FmuPoint(model_description, unzipdir, lateral_law)
    try:
        for x, u in POINTS:
            ode, A, B = (np.array(v) for v in jac(x, u))
            ode = ode.ravel()
            dx, A_ref, B_ref = ref.at(x, u)
            # The same numbers: CasADi calls the same exact derivatives.
            np.testing.assert_allclose(ode, dx, rtol=1e-13, atol=1e-13, err_msg=f"ode at {x} {u}")
            np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-12, err_msg=f"jac_x at {x} {u}")
            np.testing.assert_allclose(B, B_ref, rtol=1e-12, atol=1e-12, err_msg=f"jac_u at {x} {u}")
            # CasADi's Jacobian structure (from <ModelStructure>) holds the nonzeros.
            for k, Jr in ((1, A_ref), (2, B_ref)):
                mask = np.array(casadi.DM(jac.sparsity_out(k), 1)) != 0
                assert np.all(Jr[~mask] == 0.0), f"a nonzero outside CasADi's pattern at {x} {u}"
            # CasADi's own derivative check against finite differences.
            jac_v(x, u)
    finally:
        ref.close()
    # The validation ran (its report has a header line) and found nothing.
    lines = log.read_text().strip().splitlines()
    assert lines and lines[0].startswith("Output Input Value"), lines[:3]
    assert lines[1:] == [], "CasADi's derivative validation found:\n" + "\n".join(lines)
