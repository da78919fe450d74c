"""Issue 20, integrity: the GUID of a calibrated FMU covers its start values.

An exported FMU whose ``resources/start_values.toml`` was edited (``mu_y``), truncated
(``r = 0.165`` cut to ``r = 0.1``), given a value more or one less instantiated with OK and
ran values its modelDescription did not state. Now its binary recomputes the GUID from the
values (``fmi2/src/start_values.rs``, the rule of ``tvharness.export.values_guid``) and
refuses the instance, naming the file, in Co-Simulation and Model Exchange; the commands
say so with exit 2. Random edits (hypothesis): a value whose bits change is refused, the
same number written otherwise is accepted."""
from __future__ import annotations

import os
import re
import shutil
import struct
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import REPO, built_fmu
from tvharness import cli
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK, FmuRefusedError
from tvharness.export import START_VALUES, canonical, export_fmu, values_guid
from tvharness.fmu import Fmu, read_description

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"
VALUES = {"mu_y": 0.5, "r": 0.165, "lateral_law": 1, "coupling": True, "k_y": 0.03}
WHY = "start_values.toml: its values give the GUID"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    p = d / "p.toml"
    p.write_text('format = "tvharness-params/1"\n[parameters]\n' +
                 "\n".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}" for k, v in VALUES.items()) + "\n")
    export_fmu(p, d / "cal.fmu", fmu=built_fmu())
    return d / "cal.fmu"


def _edited(src: Path, dst: Path, change) -> Path:
    """``src`` with its start-value file's text passed through ``change``."""
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as b:
        for i in a.infolist():
            data = a.read(i)
            if i.filename == START_VALUES:
                data = change(data.decode()).encode()
            b.writestr(i, data)
    return dst


def _set(name: str, text: str):
    return lambda t: re.sub(rf"(?m)^{name} = .*$", f"{name} = {text}", t)


def test_the_exported_guid_is_the_one_its_values_give(calibrated):
    md = read_description(calibrated).md
    plain = read_description(built_fmu())
    assert md.guid == values_guid(plain.guid, VALUES, plain.parameters)
    assert canonical({"k_y": 0.03}, plain.parameters) == f"k_y=r:{struct.pack('>d', 0.03).hex()}\n"
    with Fmu(calibrated) as f, f.cosim() as r, f.model_exchange() as me:  # the untouched one instantiates
        assert r.get(["mu_y", "r"]) == {"mu_y": 0.5, "r": 0.165}
        assert me.params is not None


@pytest.mark.parametrize("what, change", [
    ("mu_y edited", _set("mu_y", "0.6")),
    ("r truncated", _set("r", "0.1")),
    ("one bit", _set("mu_y", "0.5000000000000001")),
    ("an Integer edited", _set("lateral_law", "0")),
    ("a Boolean edited", _set("coupling", "false")),
    ("a value added", lambda t: t + "phi = 0.3\n"),
    ("a value removed", lambda t: re.sub(r"(?m)^k_y = .*\n", "", t)),
])
def test_an_edited_start_value_is_refused_at_instantiation_cs_and_me(tmp_path, calibrated, what, change):
    bad = _edited(calibrated, tmp_path / "bad.fmu", change)
    with Fmu(bad) as f:
        with pytest.raises(FmuRefusedError, match=WHY):
            f.cosim()
        with pytest.raises(FmuRefusedError, match=WHY):
            f.model_exchange()


def test_commands_on_an_edited_calibrated_fmu_are_exit_2(tmp_path, calibrated, capsys):
    bad = _edited(calibrated, tmp_path / "bad.fmu", _set("r", "0.1"))
    for args in (["validate", REPO / "data" / "borealtc" / "ice_06.json", "--fmu", bad, "--out", tmp_path / "v",
                  "--no-progress"],
                 ["linearize", "--fmu", bad, "--at", "u=0.1", "--out", tmp_path / "l"],
                 ["sweep", REPO / "sweeps" / "grid.toml", "--fmu", bad, "--out", tmp_path / "s.csv", "--workers", "0",
                  "--no-progress"],
                 ["track", REPO / "paths" / "circle.toml", "--fmu", bad, "--out", tmp_path / "t"]):
        code = cli.main([str(a) for a in args])
        err = capsys.readouterr().err
        assert code == EXIT_BAD_INPUT, (args[0], err)
        assert WHY in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.fmu"]


def test_the_same_numbers_written_otherwise_are_the_same_fmu(tmp_path, calibrated, capsys):
    same = _edited(calibrated, tmp_path / "same.fmu",
                   lambda t: _set("r", "1.65e-1")(_set("mu_y", "0.50")(t)).replace("[start_values]", "[start_values]\n# a comment"))
    code = cli.main(["linearize", "--fmu", str(same), "--at", "u=0.1", "--out", str(tmp_path / "l")])
    assert code == EXIT_OK, capsys.readouterr().err


NUMBER_TEXT = st.one_of(st.floats(0.0, 5.0).map(repr), st.floats(0.0, 5.0).map(lambda x: f"{x:.3g}"),
                        st.sampled_from(["0.5", "0.50", "5e-1", "0.49999999999999994", "0.5000000000000001", "1",
                                         "0", "+0.5", "-0.0"]))


def test_random_edits_of_a_start_value(tmp_path, calibrated):
    """mu_y rewritten as random text: the instance starts exactly when the bits are the
    exported ones (and the value is a number in range); refused with the file named otherwise."""
    unzip = tmp_path / "x"
    with zipfile.ZipFile(calibrated) as z:
        z.extractall(unzip)
    sv = unzip / START_VALUES
    text = sv.read_text()
    desc = read_description(calibrated)
    bits = struct.pack(">d", 0.5)

    @settings(max_examples=max(10, EXAMPLES // 3), deadline=None, derandomize=DERANDOMIZE,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(NUMBER_TEXT)
    def run(value):
        sv.write_text(_set("mu_y", value)(text))
        with Fmu(calibrated, unzip_dir=unzip, extracted=True, description=desc) as f:
            try:
                same = struct.pack(">d", float(value)) == bits
            except ValueError:
                same = False
            if same:
                with f.cosim() as r:
                    assert r.get(["mu_y"]) == {"mu_y": 0.5}
            else:
                with pytest.raises(FmuRefusedError, match="start_values.toml"):
                    f.cosim()

    try:
        run()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
