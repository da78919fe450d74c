"""The aarch64-linux library (tools/aarch64/build-so.sh) as the robot will
load it, read with our own ELF reader (not binutils, which the build script
uses): an AArch64 shared object exporting exactly what the linux64 binary of
the FMU exports, needing nothing beyond glibc and libgcc_s, carrying the GUID
of the FMU's modelDescription.xml; and the qemu runner's refusals.

The library tests skip when it is not built (no aarch64 toolchain here:
`make aarch64`, or `make dist`, which installs it); `make test-aarch64` runs
them on the library it has just built, after the qemu test itself
(tests/aarch64/run_qemu_test.py).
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
import run_qemu_test as rq  # noqa: E402
import run_wine_test as rw  # noqa: E402

LINUX = "binaries/linux64/TrackedVehicle.so"
DEFAULT_SO = ROOT / "target/aarch64/aarch64-unknown-linux-gnu/release/libtracked_vehicle.so"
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


def test_comparison_names_the_two_platforms():
    def rec(x, verdict):
        b = lambda v: struct.pack(">d", v).hex()  # noqa: E731
        return f"S - outputs X\nR run {b(0.01)} {b(x)}\nC run {verdict} rerun repeats bitwise\n"
    a, b = rec(1.0, "ok"), rec(1.0 + 1e-9, "FAIL")
    c = rw.compare(rw.parse(a), rw.parse(b), rw.columns_of(a), 1e-12, [], names=rq.NAMES)
    assert any(p.startswith("aarch64 driver check failed") for p in c.problems), c.problems
    assert any("X at t = 0.01: x86_64 1.0, aarch64 1.000000001" in p for p in c.problems), c.problems
