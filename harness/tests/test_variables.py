"""tvharness.variables reads the FMU's own modelDescription: names, types, ranges."""
import math

import pytest

from tvharness import variables as tv
from tvh_helpers import built_fmu


@pytest.fixture(scope="module")
def fmu():
    return built_fmu()


def test_parameters_and_outputs_come_from_the_fmu(fmu):
    params = tv.parameters(fmu)
    assert params["m"].type == "Real" and params["m"].start == 1.7 and params["m"].unit == "kg"
    assert params["m"].min == 1e-3 and params["m"].max == 1e6
    assert params["traction_law"].type == "Integer"
    assert params["coupling"].type == "Boolean" and params["coupling"].start is True
    assert "h_max" in params
    outs = tv.outputs(fmu)
    assert outs[:3] == ["X", "Y", "psi"] and "d_s" in outs
    assert tv.inputs(fmu) == ["omega_L", "omega_R"]


@pytest.mark.parametrize("name,value,ok", [
    ("m", 1.8, 1.8), ("m", 2, 2.0), ("traction_law", 1, 1), ("traction_law", 1.0, 1),
    ("coupling", False, False), ("coupling", 1, True),
])
def test_coerce_accepts_and_converts(fmu, name, value, ok):
    got = tv.parameters(fmu)[name].coerce(value)
    assert got == ok and type(got) is type(ok)


@pytest.mark.parametrize("name,value,words", [
    ("m", True, "must be a number"), ("m", "1.7", "must be a number"), ("m", math.nan, "finite"),
    ("m", -1.0, "outside its declared range"), ("r", 5e-5, "outside"),
    ("traction_law", 0.7, "integer"), ("traction_law", True, "integer"), ("traction_law", 7, "outside"),
    ("coupling", 2, "true or false"),
])
def test_coerce_refuses_with_the_name(fmu, name, value, words):
    with pytest.raises(ValueError) as e:
        tv.parameters(fmu)[name].coerce(value)
    assert name in str(e.value) and words in str(e.value)


def test_check_parameters_names_unknown(fmu):
    with pytest.raises(ValueError, match="no parameter 'mass'"):
        tv.check_parameters(fmu, {"mass": 2.0})
    assert tv.check_parameters(fmu, {"m": 2, "h_max": 0.005}) == {"m": 2.0, "h_max": 0.005}
