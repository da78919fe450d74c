#!/usr/bin/env python3
"""The aarch64-linux binary under qemu-user against the x86_64 binary.

Builds the FMI 2.0 test host (tests/wine/fmi2_driver.c, the same importer
the Wine test uses) twice, natively with gcc and with aarch64-linux-gnu-gcc,
unzips the FMU once (a folder with a space in its name, so the resource URIs
carry %20), runs the native host on binaries/linux64 and the aarch64 host
under qemu-aarch64 on binaries/aarch64-linux, and compares the two record
files with the Wine test's comparison (tests/wine/run_wine_test.py):

- every Real output after every communication step of the 8 runs (the
  paper's 4/4, 4/2, 2/4 rad/s manoeuvres, 10 s from the default V0, and a
  stop-and-go run; solvers 0 and 1) and of the resumed NaN-input run:
  bitwise, or within --rtol (1e-12) relative to the output's range; the
  number of bitwise-equal values and the largest difference are reported;
- statuses, discrete results and every logger message (misuse cases: wrong
  GUID, NaN input, calls out of sequence, bad arguments, FMU states) and the
  warnings for eight forms of the resource URI: identical;
- the serialized FMU states at 5 s: bitwise equal wherever the run is;
- each host's own checks (FMU-state restore, deserialize and Reset repeat a
  run bitwise): all ok.

FMI 2.0 has no platform name for aarch64: an FMI 2.0 FMU has no
binaries/aarch64-linux, so for it the library built by
tools/aarch64/build-so.sh is given with --so and placed there in the
unzipped copy only (where FMI 3.0 puts it; the shipped FMI 2.0 FMU is
left alone). It also runs the C maths-library probe (tests/wine/libm_probe.c)
on both, to tell libm rounding from anything else.

Standard library only (no .venv needed). Exit 0 when all agree, 1 when not,
2 on a setup error (bad arguments, missing toolchain, a host that cannot run).
"""
from __future__ import annotations

import argparse
import itertools
import os
import shutil
import subprocess
import sys
import time
import urllib.parse
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
WINE = HERE.parent / "wine"
sys.path.insert(0, str(WINE))
import run_wine_test as rw  # noqa: E402  (parse, compare, the record format)

CFLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]
NAMES = ("x86_64", "aarch64")


EM_AARCH64 = 183


class SetupError(Exception):
    pass


def elf_machine(data: bytes) -> int | None:
    """e_machine of a little-endian ELF64 file, None for anything else."""
    if data[:4] != b"\x7fELF" or data[4:6] != b"\x02\x01" or len(data) < 20:
        return None
    return int.from_bytes(data[18:20], "little")


def run(cmd: list[str], *, env: dict | None = None, timeout: int = 900, what: str = "") -> subprocess.CompletedProcess:
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError as e:
        raise SetupError(f"{what or cmd[0]}: {e}") from e
    if p.returncode != 0 and what:
        raise SetupError(f"{what} failed (exit {p.returncode}): {' '.join(cmd)}\n{p.stdout}{p.stderr}")
    return p


def file_uri(path: str) -> str:
    return "file://" + urllib.parse.quote(path, safe="/")


def uri_table(res: str) -> list[tuple[str, str, str, str]]:
    """Resource URIs given to fmi2Instantiate, the same on both sides (one
    unzipped FMU, one file system): the FMU's warnings must be identical."""
    q = urllib.parse.quote(res, safe="/")
    forms = [
        ("file:///<abs> (every run uses this one)", file_uri(res)),
        ("file:/<abs>", "file:" + q),
        ("file://localhost/<abs>", "file://localhost" + q),
        ("http: URI", "http://example.org/resources"),
        ("empty string", ""),
        ("file:relative/resources", "file:relative/resources"),
        ("file://server/share", "file://server/share/resources"),
        ("file:///tmp/%zz (bad escape)", "file:///tmp/%zz/resources"),
    ]
    return [(what, u, u, "same") for what, u in forms]


def qemu_env(qemu_ld_prefix: str | None) -> dict:
    env = dict(os.environ)
    if qemu_ld_prefix:
        env["QEMU_LD_PREFIX"] = qemu_ld_prefix
    return env


def find_ld_prefix() -> str | None:
    """None when the system has its own arm64 loader (libc6:arm64, the
    glibc a Debian arm64 machine runs); else the cross one's prefix."""
    if Path("/lib/ld-linux-aarch64.so.1").exists():
        return None
    if Path("/usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1").exists():
        return "/usr/aarch64-linux-gnu"
    raise SetupError("no aarch64 dynamic loader (libc6:arm64; tools/aarch64/install-toolchain.sh installs it)")


def glibc_of(loader_env: dict, qemu: str, loader: Path) -> str:
    """The glibc version string of the loader qemu runs the host with."""
    p = run([qemu, str(loader), "--version"], env=loader_env)
    return p.stdout.splitlines()[0] if p.returncode == 0 and p.stdout else "?"


def compare_traces(a: Path, b: Path) -> list[str]:
    """Report lines on two libm traces (tests/aarch64/libm_trace.c), call by
    call: calls per function, results that differ for the same argument
    (the C libraries round differently), calls whose arguments differ (a
    difference that arose before the call)."""
    calls: dict[str, int] = {}
    result_differs: dict[str, int] = {}
    first = ""
    arg_differs = n = 0
    with a.open() as fa, b.open() as fb:
        for la, lb in itertools.zip_longest(fa, fb, fillvalue=""):
            n += 1
            fn, xa, ya = (la.split() + ["", "", ""])[:3]
            fn_b, xb, yb = (lb.split() + ["", "", ""])[:3]
            calls[fn] = calls.get(fn, 0) + 1
            if fn != fn_b or xa != xb:
                arg_differs += 1
                if not first:
                    first = f"call {n}: {fn}({xa}) on x86_64, {fn_b}({xb}) on aarch64"
            elif ya != yb:
                result_differs[fn] = result_differs.get(fn, 0) + 1
                if not first:
                    first = f"call {n}: {fn}({rw.as_float(int(xa, 16))!r}) = {rw.as_float(int(ya, 16))!r} " \
                            f"on x86_64, {rw.as_float(int(yb, 16))!r} on aarch64"
    same = n - arg_differs - sum(result_differs.values())
    return [
        f"  libm trace: {n} calls of the C maths library by the FMU ("
        + ", ".join(f"{k} {v}" for k, v in sorted(calls.items())) + ")",
        f"    same argument and same result bits on both: {same} of {n}; results differing for the same "
        f"argument: {sum(result_differs.values())}"
        + (f" ({', '.join(f'{k} {v}' for k, v in sorted(result_differs.items()))})" if result_differs else "")
        + f"; calls with other arguments: {arg_differs}" + (f"; first difference: {first}" if first else ""),
    ]


# C maths functions a Rust library may import (f64 methods that std maps to libm).
LIBM = {"acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "cos", "cosh", "erf", "erfc",
        "exp", "exp2", "expm1", "fdim", "fma", "fmod", "hypot", "ldexp", "lgamma_r", "log", "log10", "log1p",
        "log2", "pow", "sin", "sincos", "sinh", "tan", "tanh", "tgamma"}


def libm_imports(nm: str, so: Path) -> list[str]:
    """The C maths functions the library takes from the system (undefined
    dynamic symbols); a maths function Rust links in itself (e.g. the
    compiler_builtins cbrt) is not among them."""
    p = run([nm, "-D", "--undefined-only", str(so)], what=f"{nm} -D of {so.name}")
    names = {line.split()[-1].split("@")[0] for line in p.stdout.splitlines() if line.strip()}
    return sorted(names & LIBM)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", type=Path, required=True, help="an FMU with binaries/linux64 (FMI 2.0)")
    ap.add_argument("--so", type=Path, help="the aarch64 library (tools/aarch64/build-so.sh), "
                    "when the FMU has no binaries/aarch64-linux")
    ap.add_argument("--work", type=Path, default=Path("target/aarch64/qemu-test"),
                    help="scratch folder (hosts, unzipped FMU, records, report.txt)")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--cross-cc", default="aarch64-linux-gnu-gcc")
    ap.add_argument("--qemu", default="qemu-aarch64")
    ap.add_argument("--nm", default="nm")
    ap.add_argument("--cross-nm", default="aarch64-linux-gnu-nm")
    ap.add_argument("--libm-trace", action="store_true",
                    help="also run both hosts with tests/aarch64/libm_trace.c preloaded and compare every "
                    "C maths call the FMU makes (argument and result bits); about 20 s more")
    args = ap.parse_args(argv)
    t_start = time.monotonic()
    try:
        fmu = args.fmu.resolve()
        if not fmu.is_file():
            raise SetupError(f"no FMU at {fmu} (make fmu builds it)")
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            md = z.read("modelDescription.xml").decode()
        ident = md.split('modelIdentifier="', 1)[1].split('"', 1)[0] if 'modelIdentifier="' in md else ""
        if not ident:
            raise SetupError(f"{fmu}: no modelIdentifier in modelDescription.xml")
        x86_bin = f"binaries/linux64/{ident}.so"
        arm_bin = f"binaries/aarch64-linux/{ident}.so"
        if x86_bin not in names:
            raise SetupError(f"{fmu} has no {x86_bin}")
        if arm_bin not in names and not args.so:
            raise SetupError(f"{fmu} has no {arm_bin}: give the library with --so "
                             "(tools/aarch64/build-so.sh builds it)")
        if args.so and not args.so.is_file():
            raise SetupError(f"no library at {args.so} (tools/aarch64/build-so.sh builds it)")
        if args.so and elf_machine(args.so.read_bytes()) != EM_AARCH64:
            raise SetupError(f"{args.so} is not an AArch64 ELF library")
        qemu = shutil.which(args.qemu) or args.qemu
        work = args.work.resolve()
        work.mkdir(parents=True, exist_ok=True)

        t0 = time.monotonic()
        drv, probe = WINE / "fmi2_driver.c", WINE / "libm_probe.c"
        run([args.cc, *CFLAGS, "-o", str(work / "driver-x86_64"), str(drv), "-ldl", "-lm"],
            what="gcc build of the host")
        run([args.cross_cc, *CFLAGS, "-o", str(work / "driver-aarch64"), str(drv), "-ldl", "-lm"],
            what="aarch64-linux-gnu-gcc build of the host")
        run([args.cc, *CFLAGS, "-o", str(work / "libm_probe-x86_64"), str(probe), "-lm"],
            what="gcc build of the libm probe")
        run([args.cross_cc, *CFLAGS, "-o", str(work / "libm_probe-aarch64"), str(probe), "-lm"],
            what="aarch64-linux-gnu-gcc build of the libm probe")
        t_build = time.monotonic() - t0

        root = work / "tv fmu" / ident
        if root.exists():
            shutil.rmtree(root)
        root.mkdir(parents=True)
        with zipfile.ZipFile(fmu) as z:
            z.extractall(root)
        so_source = "the FMU's binaries/aarch64-linux"
        if arm_bin not in names:
            (root / arm_bin).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(args.so, root / arm_bin)
            so_source = f"{args.so} (placed in the unzipped copy only: FMI 2.0 has no aarch64 platform)"
        if elf_machine((root / arm_bin).read_bytes()) != EM_AARCH64:
            raise SetupError(f"{fmu}: {arm_bin} is not an AArch64 ELF library")

        imports = (libm_imports(args.nm, root / x86_bin), libm_imports(args.cross_nm, root / arm_bin))
        res = f"{root}/resources"
        uris = uri_table(res)
        given = [u[1] for u in uris]
        ld_prefix = find_ld_prefix()
        env = qemu_env(ld_prefix)
        loader = Path(ld_prefix or "/") / "lib" / "ld-linux-aarch64.so.1"
        out_x86, out_arm = work / "records-x86_64.txt", work / "records-aarch64.txt"
        for f in (out_x86, out_arm):
            f.unlink(missing_ok=True)
        t0 = time.monotonic()
        p_x86 = run([str(work / "driver-x86_64"), str(root), str(out_x86), *given])
        t_x86 = time.monotonic() - t0
        t0 = time.monotonic()
        p_arm = run([qemu, str(work / "driver-aarch64"), str(root), str(out_arm), *given], env=env)
        t_arm = time.monotonic() - t0
        probe_x86 = run([str(work / "libm_probe-x86_64")], what="libm probe (x86_64)").stdout
        probe_arm = run([qemu, str(work / "libm_probe-aarch64")], env=env, what="libm probe (aarch64)").stdout
        for name, p, f in (("x86_64", p_x86, out_x86), ("aarch64", p_arm, out_arm)):
            if p.returncode not in (0, 1) or not f.exists():
                raise SetupError(f"{name} host exit {p.returncode}:\n{p.stdout}{p.stderr}")
        text_x86, text_arm = out_x86.read_text(), out_arm.read_text()
        trace_lines = []
        if args.libm_trace:
            t0 = time.monotonic()
            src = HERE / "libm_trace.c"
            lib_x86, lib_arm = work / "libm_trace-x86_64.so", work / "libm_trace-aarch64.so"
            run([args.cc, "-O2", "-Wall", "-Werror", "-shared", "-fPIC", "-o", str(lib_x86), str(src), "-ldl"],
                what="gcc build of the libm tracer")
            run([args.cross_cc, "-O2", "-Wall", "-Werror", "-shared", "-fPIC", "-o", str(lib_arm), str(src), "-ldl"],
                what="aarch64-linux-gnu-gcc build of the libm tracer")
            tr_x86, tr_arm = work / "libm-trace-x86_64.txt", work / "libm-trace-aarch64.txt"
            env_x86 = dict(os.environ, LD_PRELOAD=str(lib_x86), TV_LIBM_TRACE=str(tr_x86))
            p = run([str(work / "driver-x86_64"), str(root), str(work / "records-x86_64-traced.txt"), *given],
                    env=env_x86)
            if p.returncode not in (0, 1):
                raise SetupError(f"traced x86_64 host exit {p.returncode}:\n{p.stdout}{p.stderr}")
            p = run([qemu, "-E", f"LD_PRELOAD={lib_arm}", "-E", f"TV_LIBM_TRACE={tr_arm}",
                     str(work / "driver-aarch64"), str(root), str(work / "records-aarch64-traced.txt"), *given],
                    env=env)
            if p.returncode not in (0, 1):
                raise SetupError(f"traced aarch64 host exit {p.returncode}:\n{p.stdout}{p.stderr}")
            trace_lines = compare_traces(tr_x86, tr_arm)
            trace_lines[0] += f" ({time.monotonic() - t0:.1f} s)"
        qemu_version = run([qemu, "--version"]).stdout.splitlines()[0]
        glibc_arm = glibc_of(env, qemu, loader)
    except (SetupError, OSError, zipfile.BadZipFile, subprocess.TimeoutExpired, IndexError) as e:
        print(f"qemu test: error: {e}", file=sys.stderr)
        return 2

    libm = rw.libm_differences(probe_x86, probe_arm)
    a, b = rw.parse(text_x86), rw.parse(text_arm)
    c = rw.compare(a, b, rw.columns_of(text_x86), args.rtol, uris, names=NAMES)
    n_runs = len(a.rows)
    lines = [
        f"qemu test: {fmu.name}: x86_64 (native, binaries/linux64) vs aarch64 ({qemu_version}; "
        f"binaries/aarch64-linux from {so_source})",
        f"  aarch64 C library under qemu: {loader} ({glibc_arm})",
        f"  timings: hosts built {t_build:.1f} s, x86_64 run {t_x86:.2f} s, aarch64 run under qemu {t_arm:.2f} s "
        f"({t_arm / max(t_x86, 1e-9):.0f}x), total {time.monotonic() - t_start:.1f} s",
        f"  runs: {n_runs} ({', '.join(sorted(a.rows))})",
        f"  Real outputs compared: {c.values}, bitwise equal: {c.bitwise} "
        f"({100.0 * c.bitwise / max(c.values, 1):.2f} %); runs bitwise equal: {len(c.runs_bitwise)} of "
        f"{n_runs} ({', '.join(c.runs_bitwise) or 'none'})",
        "  largest difference (relative to the output's range): "
        + (f"{c.worst[0]:.3g} ({c.worst[1]})" if c.worst[0] else "0 (all bitwise equal)"),
        "  largest difference by output: "
        + (", ".join(f"{k} {v:.2g}" for k, v in c.worst_by_output.items()) or "none"),
        f"  largest relative difference of a final X, Y, psi: {c.worst_final_pose:.3g}",
        f"  serialized FMU states at 5 s bitwise equal: {c.blobs_equal} of {len(a.blobs)}",
        f"  C maths functions the FMU imports: x86_64 {', '.join(imports[0])}; aarch64 "
        + ("the same" if imports[0] == imports[1] else ", ".join(imports[1])),
        "  C maths libraries (tests/wine/libm_probe.c), results that differ in the last bit: "
        + ", ".join(f"{f} {n} of {total}" for f, (n, total) in libm.items()),
        f"  statuses compared: {len(set(a.stats) | set(b.stats))}, logger messages: "
        f"{sum(map(len, a.logs.values()))} (x86_64) / {sum(map(len, b.logs.values()))} (aarch64), "
        f"host checks: {len(a.checks)} + {len(b.checks)}",
        *trace_lines,
        "  fmi2Instantiate warnings on the resource location (the URI shown as <URI>):",
        *c.uri_lines,
    ]
    if c.problems:
        lines.append(f"  FAILED: {len(c.problems)} problem(s):")
        lines += [f"    {p}" for p in c.problems[:40]]
        if len(c.problems) > 40:
            lines.append(f"    ... and {len(c.problems) - 40} more")
    else:
        lines.append(f"  PASSED: aarch64 under qemu agrees with x86_64 (rtol {args.rtol:g})")
    report = "\n".join(lines)
    print(report)
    (work / "report.txt").write_text(report + "\n")
    return 1 if c.problems else 0


if __name__ == "__main__":
    sys.exit(main())
