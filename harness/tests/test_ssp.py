"""SSP 1.0 out and in (issue 18 item 4): ``calibrate`` writes ``params.ssv`` beside
``params.toml``; ``export-ssp`` packages the FMU and the SSV; libcosim (libcosimpy's
``from_ssp_file`` on the unpacked package) applies the binding by itself and reports the
calibrated values after one step; fmpy's ``read_ssd`` parses the package; the SSD and the
SSV validate against the SSP 1.0 schemas; ``validate``, ``export-fmu``, ``linearize`` and
``track`` take the ``.ssv`` as they take ``params.toml``, with the same checks."""
import json
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from tvh_cli import tvh
from tvh_helpers import REPO, built_fmu, fmu_path  # noqa: F401 (fixture)
from tvh_rosbags import bag_path, read_csv, write_run
from tvharness.commands.args import fmu_parameters
from tvharness.ssp import read_ssv, schema_problems

DATA = REPO / "data" / "borealtc"
TRAIN, TEST = "sandy_loam_09a", "sandy_loam_09b"
SMALL = f'''experiments = ["{TRAIN}.json"]
test = ["{TEST}.json"]
parameters = ["mu_y", "k_y"]
[fit]
starts = 1
max_nfev = 8
'''


def tv(*args, cwd):
    return subprocess.run([sys.executable, "-m", "tvharness", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def cal(tmp_path_factory):
    """README "Your own robot": bags (here written from the shipped sandy-loam runs 09a and
    09b, ROS 1 and ROS 2 MCAP) -> import rosbag -> calibrate (two parameters, a few
    evaluations) -> its folder; the tests below run export-fmu and export-ssp on it."""
    d = tmp_path_factory.mktemp("ssp")
    for stem, kind in ((TRAIN, "ros1"), (TEST, "mcap")):
        imu, pro = read_csv(DATA / f"{stem}.imu.csv"), read_csv(DATA / f"{stem}.pro.csv")
        bag = write_run(bag_path(d / "bags", stem, kind), kind, imu, pro)
        r = tvh("import", "rosbag", bag, "--preset", "husky", "--terrain", "SANDY_LOAM", "--out", d / f"{stem}.json",
                "--name", stem)
        assert r.returncode == 0, r.stderr
    (d / "small.toml").write_text(SMALL)
    r = tv("calibrate", "small.toml", "--fmu", built_fmu(), "--out", "cal", "--no-progress", cwd=d)
    assert r.returncode in (0, 1), r.stderr   # 1: not converged in 8 evaluations (the point is saved)
    return d


def calibrated(cal) -> dict:
    return tomllib.loads((cal / "cal" / "params.toml").read_text())["parameters"]


def test_calibrate_writes_an_ssv_of_the_same_values(cal, fmu_path):
    ssv = cal / "cal" / "params.ssv"
    data = ssv.read_bytes()
    assert schema_problems(data, "ssv") == []
    got = read_ssv(ssv)
    want = calibrated(cal)
    assert got["parameters"] == want and len(want) >= 10      # bit for bit: repr of each double
    assert {type(v) for v in got["parameters"].values()} <= {float, int}
    # units from the modelDescription
    units = {v.name: v.unit for v in __import__("fmpy").read_model_description(fmu_path).modelVariables}
    assert got["units"] == {k: units[k] for k in want if isinstance(want[k], float) and units.get(k)}
    assert got["units"]["m"] == "kg" and got["units"]["k_y"] == "m"
    assert b'<ssc:Unit name="kg"><ssc:BaseUnit kg="1"/></ssc:Unit>' in data
    marker = json.loads((cal / "cal" / ".tvharness-output").read_text())
    assert "params.ssv" in marker["files"]


def test_params_ssv_is_read_like_params_toml(cal, fmu_path):
    toml, ssv = cal / "cal" / "params.toml", cal / "cal" / "params.ssv"
    assert fmu_parameters(None, ssv, fmu_path) == fmu_parameters(None, toml, fmu_path) == calibrated(cal)
    # validate --params: the same report figures
    for name, p in (("v_toml", toml), ("v_ssv", ssv)):
        r = tv("validate", f"{TEST}.json", "--fmu", fmu_path, "--out", name, "--params", p, "--no-progress", cwd=cal)
        assert r.returncode == 0, r.stderr
    a, b = (json.loads((cal / n / "summary.json").read_text())["experiments"][0]["metrics"] for n in ("v_toml", "v_ssv"))
    assert a == b
    # linearize --params (the path track takes too): the same matrices
    outs = []
    for name, p in (("l_toml", toml), ("l_ssv", ssv)):
        r = tv("linearize", "--fmu", fmu_path, "--params", p, "--steady", "omega_L=4,omega_R=3", "--out", name, cwd=cal)
        assert r.returncode == 0, r.stderr
        outs.append(json.loads((cal / name / "linearization.json").read_text()))
    assert outs[0] == outs[1] and outs[0]


def test_export_fmu_from_the_ssv(cal, fmu_path):
    r = tv("export-fmu", "--params", "cal/params.ssv", "--fmu", fmu_path, "--out", "cal_ssv.fmu", cwd=cal)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(cal / "cal_ssv.fmu") as z:
        sv = tomllib.loads(z.read("resources/start_values.toml").decode())["start_values"]
        assert z.read("documentation/calibration.ssv") == (cal / "cal" / "params.ssv").read_bytes()
    assert sv == calibrated(cal)


def libcosim_values(ssp_dir: Path, names) -> dict:
    """libcosim's execution of the unpacked package, one step: the named variables."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp_dir), step_size=10_000_000)
    idx = ex.slave_index_from_instance_name("vehicle")
    refs = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(obs)
    assert ex.step()
    out = {}
    for n in names:
        v = refs[n]
        vals = (obs.last_real_values(idx, [v.reference]) if v.type == 0 else obs.last_integer_values(idx, [v.reference])
                if v.type == 1 else obs.last_boolean_values(idx, [v.reference]))
        out[n] = vals[0]
    return out


def test_export_ssp_package(cal, fmu_path):
    pytest.importorskip("libcosimpy")
    r = tv("export-ssp", "--params", "cal/params.toml", "--fmu", fmu_path, "--out", "vehicle.ssp", cwd=cal)
    assert r.returncode == 0, r.stderr
    pkg = cal / "vehicle.ssp"
    with zipfile.ZipFile(pkg) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/TrackedVehicle.fmu", "resources/parameters.ssv"} <= names
        assert z.read("resources/TrackedVehicle.fmu") == Path(fmu_path).read_bytes()
        ssd, ssv = z.read("SystemStructure.ssd"), z.read("resources/parameters.ssv")
        z.extractall(cal / "unpacked")
    assert schema_problems(ssd, "ssd") == [] and schema_problems(ssv, "ssv") == []
    # fmpy reads the package (and validates it against the same schemas)
    from fmpy.ssp.ssd import read_ssd

    s = read_ssd(str(pkg))
    (comp,) = s.system.elements
    assert comp.name == "vehicle" and comp.source == "resources/TrackedVehicle.fmu"
    (binding,) = comp.parameterBindings
    assert binding.source == "resources/parameters.ssv"
    fm = {p.name: p for p in binding.parameterValues[0].parameters}
    want = calibrated(cal)
    assert set(fm) == set(want)
    assert all(float(fm[k].value) == float(v) for k, v in want.items())
    # libcosim applies the SSV binding by itself: the calibrated values after one step
    got = libcosim_values(cal / "unpacked", list(want))
    for k, v in want.items():
        assert abs(got[k] - v) <= 1e-12 * abs(v), (k, got[k], v)
    # different from the FMU's start values: the binding did something
    starts = {v.name: v.start for v in __import__("fmpy").read_model_description(fmu_path).modelVariables}
    assert any(float(starts[k]) != float(v) for k, v in want.items())


BAD_SSV = {
    "not_xml": ("<ssv:ParameterSet", "not well-formed"),
    "wrong_root": ('<?xml version="1.0"?><ParameterSet version="1.0" name="x"/>', "not an SSV"),
    "no_value": ('<ssv:Parameter name="k"><ssv:Real/></ssv:Parameter>', "not a valid SSV 1.0"),
    "twice": ('<ssv:Parameter name="k"><ssv:Real value="0.02"/></ssv:Parameter>'
              '<ssv:Parameter name="k"><ssv:Real value="0.03"/></ssv:Parameter>', "k is given twice"),
    "string": ('<ssv:Parameter name="k"><ssv:String value="soft"/></ssv:Parameter>', "k is a String"),
    "unit": ('<ssv:Parameter name="k"><ssv:Real value="20" unit="mm"/></ssv:Parameter>', "'mm'"),
    "unknown": ('<ssv:Parameter name="stiffness"><ssv:Real value="2"/></ssv:Parameter>', "stiffness"),
    "range": ('<ssv:Parameter name="m"><ssv:Real value="-5"/></ssv:Parameter>', "m"),
    "run_parameter": ('<ssv:Parameter name="V0"><ssv:Real value="0.3"/></ssv:Parameter>', "V0"),
    "integer_for_real": ('<ssv:Parameter name="lateral_law"><ssv:Boolean value="true"/></ssv:Parameter>',
                         "lateral_law"),
}


def ssv_doc(body: str) -> str:
    if body.startswith("<?xml") or not body.startswith("<ssv:Parameter "):
        return body
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" version="1.0" name="bad"><ssv:Parameters>' + body
            + '</ssv:Parameters><ssv:Units><ssc:Unit xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssv:Units></ssv:ParameterSet>\n')


@pytest.mark.parametrize("case", sorted(BAD_SSV))
def test_bad_ssv_is_a_clear_error_everywhere(tmp_path, fmu_path, case):
    body, word = BAD_SSV[case]
    p = tmp_path / "bad.ssv"
    p.write_text(ssv_doc(body))
    for cmd in (["export-ssp", "--params", p, "--fmu", fmu_path, "--out", tmp_path / "x.ssp"],
                ["export-fmu", "--params", p, "--fmu", fmu_path, "--out", tmp_path / "x.fmu"],
                ["track", str(REPO / "paths" / "circle.toml"), "--fmu", fmu_path, "--params", p,
                 "--out", tmp_path / "t"]):
        r = tvh(*cmd, cwd=tmp_path)
        assert r.returncode == 2, (cmd[0], r.stdout, r.stderr)
        assert word in r.stderr and str(p.name) in r.stderr and "Traceback" not in r.stderr, (cmd[0], r.stderr)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.ssv"]


def test_export_ssp_bad_out(cal, fmu_path):
    (cal / "dir.ssp").mkdir(exist_ok=True)
    for out, word in (("vehicle.zip", ".ssp"), ("dir.ssp", "folder")):
        r = tvh("export-ssp", "--params", "cal/params.toml", "--fmu", fmu_path, "--out", out, cwd=cal)
        assert r.returncode == 2 and word in r.stderr, r.stderr
    for params, fmu, word in (("cal/params.toml", "none.fmu", "--fmu none.fmu: no such file"),
                              ("cal/none.ssv", fmu_path, "cannot read it")):
        r = tvh("export-ssp", "--params", params, "--fmu", fmu, "--out", "y.ssp", cwd=cal)
        assert r.returncode == 2 and word in r.stderr and not (cal / "y.ssp").exists(), r.stderr


def test_the_readme_four_commands_parse_and_are_the_ones_tested():
    """README "Your own robot": four commands, in this order, each one the CLI accepts
    (the chain the fixture above and the tests run)."""
    import shlex

    from tvharness.commands import build_parser

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Your own robot", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    cmds = [shlex.split(line)[3:] for line in block.strip().splitlines()]
    assert [c[0] if c[0] != "import" else " ".join(c[:2]) for c in cmds] == [
        "import rosbag", "calibrate", "export-fmu", "export-ssp"]
    parser = build_parser()
    for c in cmds:
        args = parser.parse_args(c)
        assert callable(args.func)
    assert cmds[3][cmds[3].index("--params") + 1].endswith("params.ssv")
