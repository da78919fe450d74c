"""The aarch64-linux library (tools/aarch64/build-so.sh) as the robot will
load it, read with our own ELF reader (not binutils, which the build script
uses): an AArch64 shared object exporting exactly what the linux64 binary of
the FMU exports, needing nothing beyond glibc and libgcc_s, carrying the GUID
of the FMU's modelDescription.xml; the same for binaries/aarch64-linux of the
FMI 3.0 FMU against its x86_64-linux binary; and the qemu runners' refusals.

The library tests skip when it is not built (no aarch64 toolchain here:
`make aarch64`, or `make dist`, which installs it); `make test-aarch64` runs
them on the library and the FMI 3.0 FMU it has just built, after the qemu
tests themselves (tests/aarch64/run_qemu_test.py, run_qemu_fmi3.py).
"""

import os
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "aarch64"))
sys.path.insert(0, str(ROOT / "tests" / "wine"))
import run_qemu_fmi3 as rq3  # noqa: E402
import run_qemu_test as rq  # noqa: E402
import run_wine_fmi3 as w3  # noqa: E402
import run_wine_test as rw  # noqa: E402

LINUX = "binaries/linux64/TrackedVehicle.so"
DEFAULT_SO = ROOT / "target/aarch64/aarch64-unknown-linux-gnu/release/libtracked_vehicle.so"
# The FMI 3.0 FMU with aarch64-linux: make test-aarch64's copy, else make dist's FMU.
FMI3_X86, FMI3_ARM = "binaries/x86_64-linux/TrackedVehicle.so", "binaries/aarch64-linux/TrackedVehicle.so"
FMI3_CANDIDATES = (ROOT / "target/aarch64/qemu-test-fmi3/fmu/TrackedVehicle.fmu", ROOT / "dist/fmi3/TrackedVehicle.fmu")
EM_X86_64, EM_AARCH64 = 62, 183
# What every aarch64 Linux with glibc has (Debian, Ubuntu/JetPack, Raspberry Pi OS).
SYSTEM_LIBS = {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "ld-linux-aarch64.so.1"}


def elf_dynamic(data: bytes):
    """(e_machine, e_type, defined global/weak dynamic symbols, DT_NEEDED
    names, symbol versions needed) of a little-endian ELF64 file."""
    assert data[:4] == b"\x7fELF", "not an ELF file"
    assert data[4] == 2 and data[5] == 1, "not ELF64 little-endian"
    e_type, e_machine = struct.unpack_from("<HH", data, 16)
    e_shoff = struct.unpack_from("<Q", data, 40)[0]
    e_shentsize, e_shnum = struct.unpack_from("<HH", data, 58)
    sections = []
    for i in range(e_shnum):
        name, typ, _flags, _addr, off, size, link, _info, _align, entsize = struct.unpack_from(
            "<IIQQQQIIQQ", data, e_shoff + i * e_shentsize)
        sections.append((typ, off, size, link, entsize))

    def cstr(strtab, o):
        base = sections[strtab][1] + o
        return data[base:data.index(b"\0", base)].decode()

    exports, needed, versions = set(), set(), set()
    for typ, off, size, link, entsize in sections:
        if typ == 11:  # SHT_DYNSYM
            for k in range(1, size // entsize):
                st_name, st_info, _other, st_shndx = struct.unpack_from("<IBBH", data, off + k * entsize)
                if st_shndx != 0 and (st_info >> 4) in (1, 2):  # defined, GLOBAL or WEAK
                    exports.add(cstr(link, st_name))
        elif typ == 6:  # SHT_DYNAMIC
            for k in range(size // 16):
                tag, val = struct.unpack_from("<qQ", data, off + 16 * k)
                if tag == 1:  # DT_NEEDED
                    needed.add(cstr(link, val))
        elif typ == 0x6FFFFFFE:  # SHT_GNU_verneed: Verneed, then its Vernaux entries
            o = off
            while True:
                _ver, cnt, _file, aux, nxt = struct.unpack_from("<HHIII", data, o)
                a = o + aux
                for _ in range(cnt):
                    _hash, _flags, _other, vname, anext = struct.unpack_from("<IHHII", data, a)
                    versions.add(cstr(link, vname))
                    a += anext
                if not nxt:
                    break
                o += nxt
    return e_machine, e_type, exports, needed, versions


@pytest.fixture(scope="module")
def aarch64_so():
    path = Path(os.environ.get("TV_AARCH64_SO", DEFAULT_SO))
    if not path.is_file():
        pytest.skip(f"no aarch64 library at {path} (no aarch64 toolchain here; `make aarch64`)")
    return path.read_bytes()


@pytest.fixture(scope="module")
def aarch64_fmi3_fmu():
    env = os.environ.get("TV_AARCH64_FMI3_FMU")
    for path in [Path(env)] if env else FMI3_CANDIDATES:
        if path.is_file():
            with zipfile.ZipFile(path) as z:
                if FMI3_ARM in z.namelist():
                    return path
    pytest.skip(f"no FMI 3.0 FMU with {FMI3_ARM} at {env or ' or '.join(map(str, FMI3_CANDIDATES))} "
                "(no aarch64 toolchain here; `make test-aarch64` or `make dist`)")


def glibc_tuple(v: str):
    return tuple(int(x) for x in v.removeprefix("GLIBC_").split("."))


def test_aarch64_library_exports_what_linux64_exports_and_needs_only_glibc(aarch64_so, fmu_path):
    machine, e_type, exports, needed, versions = elf_dynamic(aarch64_so)
    assert machine == EM_AARCH64 and e_type == 3, (machine, e_type)  # ET_DYN
    with zipfile.ZipFile(fmu_path) as z:
        x_machine, _, x_exports, _, _ = elf_dynamic(z.read(LINUX))
    assert x_machine == EM_X86_64
    assert len(exports) == 44 and all(e.startswith("fmi2") for e in exports), sorted(exports)
    assert exports == x_exports
    assert needed <= SYSTEM_LIBS, f"the library needs {needed - SYSTEM_LIBS}"
    # glibc 2.34 (pthread_key_* moved into libc): Debian 12, Ubuntu 22.04 (JetPack 6),
    # Raspberry Pi OS 12; docs/aarch64.md. A newer symbol would drop one of them.
    glibc = max((v for v in versions if v.startswith("GLIBC_")), key=glibc_tuple)
    assert glibc_tuple(glibc) <= (2, 34), glibc


def test_aarch64_library_carries_the_guid_of_the_model_description(aarch64_so, model_description):
    assert model_description.guid.encode() in aarch64_so


def test_fmi3_aarch64_binary_exports_what_x86_64_linux_exports_and_needs_only_glibc(aarch64_fmi3_fmu):
    with zipfile.ZipFile(aarch64_fmi3_fmu) as z:
        arm, x86 = z.read(FMI3_ARM), z.read(FMI3_X86)
        token = rq3.ET.fromstring(z.read("modelDescription.xml")).get("instantiationToken")
    machine, e_type, exports, needed, versions = elf_dynamic(arm)
    assert machine == EM_AARCH64 and e_type == 3, (machine, e_type)
    x_machine, _, x_exports, _, _ = elf_dynamic(x86)
    assert x_machine == EM_X86_64
    # every function of fmi3Functions.h (3.0.1), nothing else (tools/aarch64/build-so.sh)
    assert len(exports) == 75 and all(e.startswith("fmi3") for e in exports), sorted(exports)
    assert exports == x_exports
    assert needed <= SYSTEM_LIBS, f"the library needs {needed - SYSTEM_LIBS}"
    glibc = max((v for v in versions if v.startswith("GLIBC_")), key=glibc_tuple)
    assert glibc_tuple(glibc) <= (2, 34), glibc
    assert token and token.encode() in arm and token.encode() in x86


def test_the_elf_reader_reads_the_linux64_binary_as_nm_does(fmu_path, tmp_path):
    with zipfile.ZipFile(fmu_path) as z:
        data = z.read(LINUX)
    _, _, exports, needed, _ = elf_dynamic(data)
    so = tmp_path / "TrackedVehicle.so"
    so.write_bytes(data)
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True)
    if nm.returncode != 0:
        pytest.skip("no nm")
    assert exports == {line.split()[-1].split("@")[0] for line in nm.stdout.splitlines() if line.strip()}
    assert "libc.so.6" in needed


# --- the runner: refusals before anything is built or written -------------

def test_runner_refuses_an_fmi2_fmu_without_the_library(fmu_path, tmp_path, capsys):
    work = tmp_path / "work"
    assert rq.main(["--fmu", fmu_path, "--work", str(work)]) == 2
    assert "has no binaries/aarch64-linux/TrackedVehicle.so: give the library with --so" in capsys.readouterr().err
    assert not work.exists()


def test_runner_refuses_a_library_that_is_not_aarch64(fmu_path, tmp_path, capsys):
    x86 = tmp_path / "x86.so"
    with zipfile.ZipFile(fmu_path) as z:
        x86.write_bytes(z.read(LINUX))
    work = tmp_path / "work"
    assert rq.main(["--fmu", fmu_path, "--so", str(x86), "--work", str(work)]) == 2
    assert "is not an AArch64 ELF library" in capsys.readouterr().err
    assert not work.exists()


def test_runner_refuses_a_missing_fmu(tmp_path, capsys):
    assert rq.main(["--fmu", str(tmp_path / "none.fmu"), "--work", str(tmp_path / "w")]) == 2
    assert "no FMU at" in capsys.readouterr().err


def _fmi3_fmu_without_aarch64(src: Path, dst: Path) -> Path:
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for info in zi.infolist():
            if not info.filename.startswith("binaries/aarch64-linux/"):
                zo.writestr(info, zi.read(info))
    return dst


def test_fmi3_runner_refuses_an_fmu_without_aarch64_and_a_library_that_is_not_aarch64(
        aarch64_fmi3_fmu, tmp_path, capsys):
    fmu = _fmi3_fmu_without_aarch64(aarch64_fmi3_fmu, tmp_path / "x86-only.fmu")
    work = tmp_path / "work"
    assert rq3.main(["--fmu", str(fmu), "--work", str(work)]) == 2
    assert "has no binaries/aarch64-linux/TrackedVehicle.so: package it (make dist) or give the library with --so" \
        in capsys.readouterr().err
    x86 = tmp_path / "x86.so"
    with zipfile.ZipFile(fmu) as z:
        x86.write_bytes(z.read(FMI3_X86))
    assert rq3.main(["--fmu", str(fmu), "--so", str(x86), "--work", str(work)]) == 2
    assert "is not an AArch64 ELF library" in capsys.readouterr().err
    assert not work.exists()


def test_fmi3_runner_refuses_an_fmi2_fmu_and_a_missing_fmu(fmu_path, tmp_path, capsys):
    work = tmp_path / "work"
    assert rq3.main(["--fmu", fmu_path, "--work", str(work)]) == 2
    assert "is not an FMI 3.0 FMU (fmiVersion '2.0')" in capsys.readouterr().err
    assert rq3.main(["--fmu", str(tmp_path / "none.fmu"), "--work", str(work)]) == 2
    assert "no FMU at" in capsys.readouterr().err
    assert not work.exists()


def test_fmi3_comparison_names_the_two_platforms_and_the_value():
    def rec(x, verdict):
        b = lambda v: struct.pack(">d", v).hex()  # noqa: E731
        return f"R cs-0 {b(0.01)} {b(x)}\nC cs-0 {verdict} rerun\n"
    a, b = w3.records(rec(1.0, "ok")), w3.records(rec(1.0 + 1e-9, "FAIL"))
    problems, values, bitwise, worst, _ = w3.compare(a, b, 1e-12, names=rq3.NAMES)
    assert (values, bitwise) == (2, 1) and abs(worst[0] - 1e-9 / (1.0 + 1e-9)) < 1e-15, (values, bitwise, worst)
    assert "aarch64 driver check failed: cs-0 FAIL rerun" in problems, problems
    assert "cs-0 column 1 at t = 0.01: x86_64 1.0, aarch64 1.000000001" in problems, problems
    a2 = w3.records(rec(1.0 + 1e-13, "ok"))
    assert w3.compare(a, a2, 1e-12, names=rq3.NAMES)[0] == []


def test_comparison_names_the_two_platforms():
    def rec(x, verdict):
        b = lambda v: struct.pack(">d", v).hex()  # noqa: E731
        return f"S - outputs X\nR run {b(0.01)} {b(x)}\nC run {verdict} rerun repeats bitwise\n"
    a, b = rec(1.0, "ok"), rec(1.0 + 1e-9, "FAIL")
    c = rw.compare(rw.parse(a), rw.parse(b), rw.columns_of(a), 1e-12, [], names=rq.NAMES)
    assert any(p.startswith("aarch64 driver check failed") for p in c.problems), c.problems
    assert any("X at t = 0.01: x86_64 1.0, aarch64 1.000000001" in p for p in c.problems), c.problems
