"""The two-platform FMU (binaries/linux64 + binaries/win64) as shipped, and
the comparison of the Wine test (tests/wine/run_wine_test.py).

The FMU tests skip when the FMU under test has no win64 binary (no Windows
toolchain on this machine: `make fmu-win64`); `make test` builds it with
win64 wherever the toolchain can be installed. The Wine run itself is
`make test-win64`.
"""

import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "wine"))
import run_wine_test as rw  # noqa: E402

WIN = "binaries/win64/TrackedVehicle.dll"
LINUX = "binaries/linux64/TrackedVehicle.so"
# DLLs every Windows 10 or later has (the FMU must not need mingw's runtime
# DLLs, e.g. libgcc_s_seh-1.dll or libwinpthread-1.dll).
SYSTEM_DLLS = {"kernel32.dll", "ntdll.dll", "msvcrt.dll", "userenv.dll", "ws2_32.dll",
               "advapi32.dll", "bcrypt.dll", "bcryptprimitives.dll"}


@pytest.fixture(scope="module")
def two_platform_fmu(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        if WIN not in z.namelist():
            pytest.skip(f"{fmu_path} has no win64 binary (no Windows toolchain here; `make fmu-win64`)")
    return fmu_path


def pe_exports_imports(dll: bytes):
    """(exported names, imported DLL names) of a PE32+ DLL, from its headers."""
    assert dll[:2] == b"MZ"
    pe = struct.unpack_from("<I", dll, 0x3C)[0]
    assert dll[pe:pe + 4] == b"PE\0\0"
    machine, n_sections = struct.unpack_from("<HH", dll, pe + 4)
    opt_size, characteristics = struct.unpack_from("<HH", dll, pe + 20)
    assert machine == 0x8664, f"machine {machine:#x} is not x86-64"
    assert characteristics & 0x2000, "not a DLL"
    opt = pe + 24
    assert struct.unpack_from("<H", dll, opt)[0] == 0x20B, "not PE32+"
    export_rva, _ = struct.unpack_from("<II", dll, opt + 112)
    import_rva, _ = struct.unpack_from("<II", dll, opt + 120)
    sections = []
    for i in range(n_sections):
        s = opt + opt_size + 40 * i
        vsize, va, rawsize, raw = struct.unpack_from("<IIII", dll, s + 8)
        sections.append((va, max(vsize, rawsize), raw))

    def off(rva):
        for va, size, raw in sections:
            if va <= rva < va + size:
                return rva - va + raw
        raise ValueError(f"RVA {rva:#x} in no section")

    def cstr(rva):
        o = off(rva)
        return dll[o:dll.index(b"\0", o)].decode()

    n_names, names_rva = struct.unpack_from("<I", dll, off(export_rva) + 24)[0], \
        struct.unpack_from("<I", dll, off(export_rva) + 32)[0]
    exports = {cstr(struct.unpack_from("<I", dll, off(names_rva) + 4 * i)[0]) for i in range(n_names)}
    imports, d = set(), off(import_rva)
    while True:
        name_rva = struct.unpack_from("<I", dll, d + 12)[0]
        if name_rva == 0:
            break
        imports.add(cstr(name_rva))
        d += 20
    return exports, imports


def test_fmpy_validates_the_two_platform_fmu(two_platform_fmu):
    from fmpy import supported_platforms
    from fmpy.validation import validate_fmu

    assert validate_fmu(two_platform_fmu) == []
    assert {"linux64", "win64"} <= set(supported_platforms(two_platform_fmu))


def test_both_binaries_carry_the_guid_of_the_model_description(two_platform_fmu, model_description):
    with zipfile.ZipFile(two_platform_fmu) as z:
        for b in (LINUX, WIN):
            assert model_description.guid.encode() in z.read(b), b


def test_win64_binary_exports_what_linux64_exports_and_needs_only_system_dlls(two_platform_fmu, tmp_path):
    with zipfile.ZipFile(two_platform_fmu) as z:
        exports, imports = pe_exports_imports(z.read(WIN))
        so = tmp_path / "TrackedVehicle.so"
        so.write_bytes(z.read(LINUX))
    assert exports and all(e.startswith("fmi2") for e in exports), sorted(exports)
    if shutil.which("nm"):
        out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                             check=True).stdout
        linux = {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}
        assert exports == linux
    unexpected = {i for i in imports
                  if i.lower() not in SYSTEM_DLLS and not i.lower().startswith("api-ms-win-")}
    assert not unexpected, f"the DLL needs {unexpected}, which Windows does not ship"


# --- the comparison of the Wine test, on made-up record files ------------

def bits(x: float) -> str:
    return struct.pack(">d", x).hex()


def records(rows, logs=(), stats=(), checks=()):
    lines = ["I platform test", "S - outputs X vy"]
    for case, t, x, vy in rows:
        lines.append(f"R {case} {bits(t)} {bits(x)} {bits(vy)}")
    lines += [f"L {case} {msg}" for case, msg in logs]
    lines += [f"S {case} {label} {v}" for case, label, v in stats]
    lines += [f"C {case} {verdict} {label}" for case, verdict, label in checks]
    return "\n".join(lines) + "\n"


BASE = [("run", 0.01, 0.5, 1e-21), ("run", 0.02, 1.0, -2e-21)]


def compare(a: str, b: str, uris=()):
    ra, rb = rw.parse(a), rw.parse(b)
    return rw.compare(ra, rb, rw.columns_of(a), 1e-12, list(uris))


def test_compare_bitwise_equal_records_pass():
    c = compare(records(BASE), records(BASE))
    assert c.problems == [] and c.values == c.bitwise == 6 and c.runs_bitwise == ["run"]


def test_compare_one_ulp_passes_and_is_reported_not_bitwise():
    x = 1.0
    other = [BASE[0], ("run", 0.02, x + 2.220446049250313e-16, -2e-21)]
    c = compare(records(BASE), records(other))
    assert c.problems == [] and c.bitwise == 5 and c.runs_bitwise == []
    assert 1e-16 < c.worst[0] < 1e-15 and "X at t = 0.02" in c.worst[1]


def test_compare_fails_above_rtol_and_for_noise_uses_the_floor():
    too_far = [BASE[0], ("run", 0.02, 1.0 + 1e-11, -2e-21)]
    c = compare(records(BASE), records(too_far))
    assert len(c.problems) == 1 and "X at t = 0.02" in c.problems[0]
    # vy: rounding noise around zero (1e-21 against 3e-21): within the floor
    noise = [BASE[0], ("run", 0.02, 1.0, 3e-21)]
    assert compare(records(BASE), records(noise)).problems == []


def test_compare_reports_different_statuses_messages_and_failed_checks():
    a = records(BASE, logs=[("m", "3 logStatusError fmi2DoStep: Illegal call sequence")],
                stats=[("m", "DoStep", 3)], checks=[("run", "ok", "rerun repeats bitwise")])
    b = records(BASE, logs=[("m", "3 logStatusError fmi2DoStep: something else")],
                stats=[("m", "DoStep", 0)], checks=[("run", "FAIL", "rerun repeats bitwise")])
    problems = compare(a, b).problems
    assert any(p.startswith("status m DoStep") for p in problems)
    assert any(p.startswith("log m #0") for p in problems)
    assert any("win64 driver check failed" in p for p in problems)
    assert compare(a, a).problems == []


def test_compare_uri_modes():
    uris = [("natural", "file:///a", "file:///C:/a", "same"), ("drive", "file:/a", "file:C:/a", "xfail"),
            ("unc", "file://s/x", "file://s/x", "info")]
    warn = "1 logStatusWarning fmi2Instantiate: resource location \"<URI>\" is not an absolute path"
    a = records(BASE, stats=[(f"uri{i}", "instance_is_null", 0) for i in range(3)])
    b = records(BASE, logs=[("uri1", warn), ("uri2", warn)],
                stats=[(f"uri{i}", "instance_is_null", 0) for i in range(3)])
    c = compare(a, b, uris)
    assert c.problems == [] and len(c.xfail) == 1 and "XFAIL" in c.xfail[0]
    assert "XPASS" in compare(a, a, uris).xfail[0]
    b2 = records(BASE, logs=[("uri0", warn)], stats=[(f"uri{i}", "instance_is_null", 0) for i in range(3)])
    assert any("resource URI natural" in p for p in compare(a, b2, uris).problems)
