#!/usr/bin/env python3
"""The FMI 3.0 FMU's x86_64-windows binary under Wine against its x86_64-linux binary.

Builds tests/wine/fmi3_driver.c with gcc and with mingw-w64 (and the test-only
ProcessPrng shim of tests/wine/shim/, beside the Windows driver only), unzips
dist/fmi3/TrackedVehicle.fmu once for each side (a path with a space), runs the
native driver on binaries/x86_64-linux and the Windows one under Wine on
binaries/x86_64-windows (resourcePath a native path, C:\\...\\resources\\ on
Windows), and compares the two record files:

- every output after every 10 ms of the 8 Co-Simulation runs (the paper's
  4/4, 4/2, 2/4 rad/s and a stop-and-go, solvers 0 and 1), the Model Exchange
  stop-and-go (explicit Euler with the state events) and an adjoint derivative:
  bitwise, or within --rtol (1e-12) of the output's range;
- statuses, logged messages, serialized FMU states at 5 s: identical;
- each driver's own checks (FMU-state restore, deserialize and fmi3Reset
  repeat a run bitwise): all ok.

Standard library only. Exit 0 when all agree, 1 when not, 2 on a setup error.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
LINUX_BIN = "binaries/x86_64-linux/TrackedVehicle.so"
WIN_BIN = "binaries/x86_64-windows/TrackedVehicle.dll"
CFLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]


class SetupError(Exception):
    pass


def sh(cmd, what=None, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=kw.pop("timeout", 600), **kw)
    if what and p.returncode != 0:
        raise SetupError(f"{what} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return p


def records(text: str):
    rows, other = {}, {}
    for line in text.splitlines():
        kind, _, rest = line.partition(" ")
        if kind == "R":
            case, *vals = rest.split(" ")
            rows.setdefault(case, []).append([int(v, 16) for v in vals])
        elif kind in ("S", "L", "B", "C"):
            other.setdefault(kind, []).append(rest)
        elif line:
            raise SetupError(f"unknown record {line[:80]!r}")
    return rows, other


def as_float(b: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", b))[0]


def compare(lin, win, rtol, names=("linux", "windows")):
    """Problems, values compared, bitwise-equal values, (largest difference,
    where) and the number of checks of two drivers' records (`names`: the
    two platforms, for the messages)."""
    (rl, ol), (rw, ow) = lin, win
    problems, values, bitwise, worst = [], 0, 0, (0.0, "")
    if set(rl) != set(rw):
        problems.append(f"different runs: {sorted(set(rl) ^ set(rw))}")
    for case in sorted(set(rl) & set(rw)):
        a, b = rl[case], rw[case]
        if len(a) != len(b):
            problems.append(f"{case}: {len(a)} rows on {names[0]}, {len(b)} on {names[1]}")
            continue
        scale = [max(max(abs(as_float(r[j])) for r in a + b), 1e-6) for j in range(len(a[0]))]
        for ra, rb in zip(a, b):
            for j, (x, y) in enumerate(zip(ra, rb)):
                values += 1
                if x == y:
                    bitwise += 1
                    continue
                fx, fy = as_float(x), as_float(y)
                d = abs(fx - fy) / scale[j] if not (math.isnan(fx) or math.isnan(fy)) else math.inf
                if d > worst[0]:
                    worst = (d, f"{case} column {j} at t = {as_float(ra[0]):g}")
                if d > rtol:
                    problems.append(f"{case} column {j} at t = {as_float(ra[0]):g}: {names[0]} {fx!r}, {names[1]} {fy!r}")
    for kind, label in (("S", "statuses"), ("L", "messages"), ("B", "serialized FMU states")):
        if ol.get(kind, []) != ow.get(kind, []):
            diff = [f"{x} | {y}" for x, y in zip(ol.get(kind, []), ow.get(kind, [])) if x != y][:5]
            problems.append(f"{label} differ: {diff or 'in number'}")
    for name, o in zip(names, (ol, ow)):
        for c in o.get("C", []):
            if " FAIL " in f" {c} ":
                problems.append(f"{name} driver check failed: {c}")
    return problems, values, bitwise, worst, len(ol.get("C", []))


def find_wine() -> str:
    for c in ("wine64", "wine", "/usr/lib/wine/wine64"):
        p = shutil.which(c) or (c if Path(c).is_file() else None)
        if p:
            return p
    raise SetupError("Wine is not installed (tools/win64/install-toolchain.sh installs it)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", type=Path, default=Path("dist/fmi3/TrackedVehicle.fmu"))
    ap.add_argument("--work", type=Path, default=Path("target/win64/wine-test-fmi3"))
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--mingw", default="x86_64-w64-mingw32-gcc-posix")
    args = ap.parse_args(argv)
    t_start = time.monotonic()
    try:
        fmu = args.fmu.resolve()
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            root = ET.fromstring(z.read("modelDescription.xml"))
        missing = [b for b in (LINUX_BIN, WIN_BIN) if b not in names]
        if missing:
            raise SetupError(f"{fmu} has no {', '.join(missing)} (make dist builds it)")
        token = root.get("instantiationToken")
        vrs = [o.get("valueReference") for o in root.find("ModelStructure").findall("Output")]
        work = args.work.resolve()
        win_dir = work / "win"
        win_dir.mkdir(parents=True, exist_ok=True)
        src = HERE / "fmi3_driver.c"
        sh([args.cc, *CFLAGS, "-o", str(work / "fmi3_driver-linux"), str(src), "-ldl", "-lm"], "gcc build of the driver")
        sh([args.mingw, *CFLAGS, "-static", "-o", str(win_dir / "fmi3_driver.exe"), str(src)], "mingw build of the driver")
        sh([args.mingw, "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-o", str(win_dir / "bcryptprimitives.dll"),
            str(HERE / "shim" / "bcryptprimitives.c"), "-ladvapi32"], "mingw build of the ProcessPrng shim")
        wine = find_wine()
        prefix = work / "wineprefix"
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        env.update(WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
        if not (prefix / "system.reg").exists():
            sh([wine, "wineboot", "-i"], "wineboot", env=env, timeout=300)
        lin_root = work / "tv linux" / "TrackedVehicle"
        win_root = prefix / "drive_c" / "tv wine" / "TrackedVehicle"
        for d in (lin_root, win_root):
            if d.exists():
                shutil.rmtree(d)
            d.mkdir(parents=True)
            with zipfile.ZipFile(fmu) as z:
                z.extractall(d)
        out_lin, out_win = work / "records-linux.txt", work / "records-windows.txt"
        for f in (out_lin, out_win):
            f.unlink(missing_ok=True)
        t0 = time.monotonic()
        p_lin = sh([str(work / "fmi3_driver-linux"), str(lin_root / LINUX_BIN), f"{lin_root}/resources/", str(out_lin),
                    token, *vrs])
        t_lin = time.monotonic() - t0
        t0 = time.monotonic()
        w = "C:\\tv wine\\TrackedVehicle"
        p_win = sh([wine, str(win_dir / "fmi3_driver.exe"), w + "\\" + WIN_BIN.replace("/", "\\"), w + "\\resources\\",
                    "Z:" + str(out_win).replace("/", "\\"), token, *vrs], cwd=win_dir, env=env)
        t_win = time.monotonic() - t0
        wineserver = Path(wine).with_name("wineserver")
        if wineserver.exists():
            sh([str(wineserver), "-k"], env=env)
        for name, p, f in (("linux", p_lin, out_lin), ("windows", p_win, out_win)):
            if p.returncode not in (0, 1) or not f.exists():
                raise SetupError(f"{name} driver exit {p.returncode}:\n{p.stdout}{p.stderr}")
        lin, win = records(out_lin.read_text()), records(out_win.read_text())
    except (SetupError, OSError, zipfile.BadZipFile, subprocess.TimeoutExpired) as e:
        print(f"wine test (FMI 3.0): error: {e}", file=sys.stderr)
        return 2
    problems, values, bitwise, worst, n_checks = compare(lin, win, args.rtol)
    lines = [
        f"wine test (FMI 3.0): {fmu.name}: x86_64-linux (native) vs x86_64-windows ({sh([wine, '--version'], env=env).stdout.strip()})",
        f"  runs: {len(lin[0])} ({', '.join(sorted(lin[0]))}); linux {t_lin:.2f} s, windows {t_win:.2f} s, "
        f"total {time.monotonic() - t_start:.1f} s",
        f"  values compared: {values}, bitwise equal: {bitwise} ({100.0 * bitwise / max(values, 1):.2f} %); "
        "largest difference (relative to the output's range): "
        + (f"{worst[0]:.3g} ({worst[1]})" if worst[0] else "0 (all bitwise equal)"),
        f"  statuses, messages and FMU-state blobs compared; driver checks: {n_checks} per side",
    ]
    lines += [f"  FAILED: {p}" for p in problems[:40]] or [f"  PASSED: x86_64-windows under Wine agrees with x86_64-linux (rtol {args.rtol:g})"]
    report = "\n".join(lines)
    print(report)
    (work / "report.txt").write_text(report + "\n")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
