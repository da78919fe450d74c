#!/usr/bin/env python3
"""The FMI 3.0 FMU's aarch64-linux binary under qemu-user against its x86_64-linux binary.

Builds the FMI 3.0 test host (tests/wine/fmi3_driver.c, the importer of the
Wine test of the FMI 3.0 FMU) twice, natively with gcc and with
aarch64-linux-gnu-gcc, unzips the FMU once (into a folder with a space in
its name), runs the native host on binaries/x86_64-linux and the aarch64
host under qemu-aarch64 on binaries/aarch64-linux of that same unzipped
copy, and compares the two record files with the Wine test's comparison
(tests/wine/run_wine_fmi3.py):

- every output after every 10 ms of the 8 Co-Simulation runs (the paper's
  4/4, 4/2, 2/4 rad/s manoeuvres and a stop-and-go, solvers 0 and 1), the
  Model Exchange stop-and-go (explicit Euler, 1 ms, with the state events)
  and an adjoint derivative: bitwise, or within --rtol (1e-12) relative to
  the output's range; the number of bitwise-equal values and the largest
  difference are reported;
- statuses, logged messages (misuse: a wrong instantiation token, a call
  out of sequence, a NaN input, a parameter out of range) and the
  serialized FMU states at 5 s: identical;
- each host's own checks (FMU-state restore, deserialize and fmi3Reset
  repeat a run bitwise): all ok.

The FMU must carry binaries/aarch64-linux (`make dist` packages it; `make
test-aarch64` packages a copy of its own, target/aarch64/qemu-test-fmi3/);
--so puts a library there in the unzipped copy instead.

Standard library only (no .venv needed). Exit 0 when all agree, 1 when not,
2 on a setup error (bad arguments, missing toolchain, a host that cannot run).
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
WINE = HERE.parent / "wine"
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(WINE))
import run_qemu_test as rq  # noqa: E402  (elf_machine, run, the qemu environment)
import run_wine_fmi3 as w3  # noqa: E402  (records, compare)

CFLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]
NAMES = ("x86_64", "aarch64")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", type=Path, required=True,
                    help="an FMI 3.0 FMU with binaries/x86_64-linux (and binaries/aarch64-linux, or give --so)")
    ap.add_argument("--so", type=Path, help="an aarch64 library to place into the unzipped copy "
                    "(tools/aarch64/build-so.sh tracked_vehicle_fmi3 3), when the FMU has no aarch64-linux")
    ap.add_argument("--work", type=Path, default=Path("target/aarch64/qemu-test-fmi3"),
                    help="scratch folder (hosts, unzipped FMU, records, report.txt)")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--cross-cc", default="aarch64-linux-gnu-gcc")
    ap.add_argument("--qemu", default="qemu-aarch64")
    args = ap.parse_args(argv)
    t_start = time.monotonic()
    try:
        fmu = args.fmu.resolve()
        if not fmu.is_file():
            raise rq.SetupError(f"no FMU at {fmu} (make fmi3 builds it)")
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            md = ET.fromstring(z.read("modelDescription.xml"))
        if md.get("fmiVersion", "").split(".")[0] != "3":
            raise rq.SetupError(f"{fmu} is not an FMI 3.0 FMU (fmiVersion {md.get('fmiVersion')!r})")
        cs = md.find("CoSimulation")
        ident = cs.get("modelIdentifier") if cs is not None else None
        token = md.get("instantiationToken")
        if not ident or not token:
            raise rq.SetupError(f"{fmu}: no CoSimulation modelIdentifier or instantiationToken")
        x86_bin = f"binaries/x86_64-linux/{ident}.so"
        arm_bin = f"binaries/aarch64-linux/{ident}.so"
        if x86_bin not in names:
            raise rq.SetupError(f"{fmu} has no {x86_bin}")
        if arm_bin not in names and not args.so:
            raise rq.SetupError(f"{fmu} has no {arm_bin}: package it (make dist) or give the library with --so")
        if args.so and not args.so.is_file():
            raise rq.SetupError(f"no library at {args.so} (tools/aarch64/build-so.sh tracked_vehicle_fmi3 3)")
        if args.so and rq.elf_machine(args.so.read_bytes()) != rq.EM_AARCH64:
            raise rq.SetupError(f"{args.so} is not an AArch64 ELF library")
        vrs = [o.get("valueReference") for o in md.find("ModelStructure").findall("Output")]
        qemu = shutil.which(args.qemu) or args.qemu
        work = args.work.resolve()
        work.mkdir(parents=True, exist_ok=True)

        t0 = time.monotonic()
        src = WINE / "fmi3_driver.c"
        rq.run([args.cc, *CFLAGS, "-o", str(work / "fmi3_driver-x86_64"), str(src), "-ldl", "-lm"],
               what="gcc build of the FMI 3.0 host")
        rq.run([args.cross_cc, *CFLAGS, "-o", str(work / "fmi3_driver-aarch64"), str(src), "-ldl", "-lm"],
               what="aarch64-linux-gnu-gcc build of the FMI 3.0 host")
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
            so_source = f"{args.so} (placed in the unzipped copy)"
        if rq.elf_machine((root / arm_bin).read_bytes()) != rq.EM_AARCH64:
            raise rq.SetupError(f"{fmu}: {arm_bin} is not an AArch64 ELF library")
        if rq.elf_machine((root / x86_bin).read_bytes()) != 62:  # EM_X86_64
            raise rq.SetupError(f"{fmu}: {x86_bin} is not an x86-64 ELF library")

        ld_prefix = rq.find_ld_prefix()
        env = rq.qemu_env(ld_prefix)
        res = f"{root}/resources/"
        out_x86, out_arm = work / "records-x86_64.txt", work / "records-aarch64.txt"
        for f in (out_x86, out_arm):
            f.unlink(missing_ok=True)
        t0 = time.monotonic()
        p_x86 = rq.run([str(work / "fmi3_driver-x86_64"), str(root / x86_bin), res, str(out_x86), token, *vrs])
        t_x86 = time.monotonic() - t0
        t0 = time.monotonic()
        p_arm = rq.run([qemu, str(work / "fmi3_driver-aarch64"), str(root / arm_bin), res, str(out_arm), token, *vrs],
                       env=env)
        t_arm = time.monotonic() - t0
        for name, p, f in (("x86_64", p_x86, out_x86), ("aarch64", p_arm, out_arm)):
            if p.returncode not in (0, 1) or not f.exists():
                raise rq.SetupError(f"{name} host exit {p.returncode}:\n{p.stdout}{p.stderr}")
        a, b = w3.records(out_x86.read_text()), w3.records(out_arm.read_text())
        qemu_version = rq.run([qemu, "--version"]).stdout.splitlines()[0]
    except (rq.SetupError, w3.SetupError, OSError, zipfile.BadZipFile, ET.ParseError,
            rq.subprocess.TimeoutExpired, AttributeError) as e:
        print(f"qemu test (FMI 3.0): error: {e}", file=sys.stderr)
        return 2

    problems, values, bitwise, worst, n_checks = w3.compare(a, b, args.rtol, names=NAMES)
    runs = sorted(a[0])
    runs_bitwise = [r for r in runs if r in b[0] and a[0][r] == b[0][r]]
    lines = [
        f"qemu test (FMI 3.0): {fmu.name}: x86_64 (native, binaries/x86_64-linux) vs aarch64 ({qemu_version}; "
        f"binaries/aarch64-linux from {so_source})",
        f"  timings: hosts built {t_build:.1f} s, x86_64 run {t_x86:.2f} s, aarch64 run under qemu {t_arm:.2f} s "
        f"({t_arm / max(t_x86, 1e-9):.0f}x), total {time.monotonic() - t_start:.1f} s",
        f"  runs: {len(runs)} ({', '.join(runs)}); runs bitwise equal: {len(runs_bitwise)} of {len(runs)}",
        f"  values compared: {values}, bitwise equal: {bitwise} ({100.0 * bitwise / max(values, 1):.2f} %); "
        "largest difference (relative to the output's range): "
        + (f"{worst[0]:.3g} ({worst[1]})" if worst[0] else "0 (all bitwise equal)"),
        f"  statuses {len(a[1].get('S', []))}, logged messages {len(a[1].get('L', []))}, serialized FMU states "
        f"{len(a[1].get('B', []))} compared; host checks: {n_checks} per side",
    ]
    lines += [f"  FAILED: {p}" for p in problems[:40]] or [
        f"  PASSED: aarch64 under qemu agrees with x86_64 (rtol {args.rtol:g})"]
    report = "\n".join(lines)
    print(report)
    (work / "report.txt").write_text(report + "\n")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
