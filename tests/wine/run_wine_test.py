#!/usr/bin/env python3
"""The win64 binary under Wine against the linux64 binary, from one .fmu.

Builds tests/wine/fmi2_driver.c twice (gcc for Linux, mingw-w64 for
Windows) and the test-only ProcessPrng shim (tests/wine/shim/), unzips the
FMU once for each side (a path with a space, so the resource URIs carry
%20), runs the native driver on binaries/linux64 and the Windows driver
under Wine on binaries/win64 (loaded from C:\\, instantiated with a
file:///C:/ resource URI), and compares the two record files:

- every Real output after every communication step of the 8 runs (paper's
  4/4, 4/2, 2/4 rad/s and stop-and-go, solvers 0 and 1): bitwise, or within
  --rtol (1e-12) relative; the largest difference is reported;
- statuses, discrete results and every logger message (misuse cases: wrong
  GUID, NaN input, calls out of sequence, bad arguments, FMU states):
  identical;
- the FMU's warnings for the resource URIs (C:, Z:, file:/, localhost
  forms on Windows; the same forms on Linux): identical, reported apart;
- each driver's own checks (FMU-state restore, deserialize and Reset
  repeat a run bitwise): all ok.

Standard library only (no .venv needed). Exit 0 when all agree, 1 when not,
2 on a setup error. The shim is placed beside the test driver only, never
into an FMU.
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
import urllib.parse
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
LINUX_BIN = "binaries/linux64/TrackedVehicle.so"
WIN_BIN = "binaries/win64/TrackedVehicle.dll"
CFLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]


class SetupError(Exception):
    pass


@dataclass
class Records:
    """One driver's output file, parsed."""

    info: dict[str, str] = field(default_factory=dict)
    rows: dict[str, list[list[int]]] = field(default_factory=dict)  # IEEE bits
    stats: dict[tuple[str, str], str] = field(default_factory=dict)
    logs: dict[str, list[str]] = field(default_factory=dict)
    checks: dict[tuple[str, str], str] = field(default_factory=dict)
    blobs: dict[str, str] = field(default_factory=dict)  # serialized FMU states, hex


def parse(text: str) -> Records:
    r = Records()
    for n, line in enumerate(text.splitlines(), 1):
        kind, _, rest = line.partition(" ")
        if kind == "I":
            k, _, v = rest.partition(" ")
            r.info[k] = v
        elif kind == "R":
            case, *vals = rest.split(" ")
            r.rows.setdefault(case, []).append([int(v, 16) for v in vals])
        elif kind == "S":
            case, label, value = rest.split(" ", 2)
            r.stats[(case, label)] = value
        elif kind == "L":
            case, _, msg = rest.partition(" ")
            r.logs.setdefault(case, []).append(msg)
        elif kind == "B":
            case, blob = rest.split(" ", 1)
            r.blobs[case] = blob
        elif kind == "C":
            case, verdict, label = rest.split(" ", 2)
            r.checks[(case, label)] = verdict
        elif line:
            raise ValueError(f"line {n}: unknown record {line!r}")
    return r


def as_float(b: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", b))[0]


def rel_diff(a: float, b: float) -> float:
    """|a-b| / max(|a|, |b|); 0 for equal values, inf when one is NaN."""
    if a == b:
        return 0.0
    if math.isnan(a) or math.isnan(b):
        return 0.0 if (math.isnan(a) and math.isnan(b)) else math.inf
    return abs(a - b) / max(abs(a), abs(b))


@dataclass
class Comparison:
    problems: list[str] = field(default_factory=list)
    values: int = 0
    bitwise: int = 0
    runs_bitwise: list[str] = field(default_factory=list)
    worst: tuple[float, str] = (0.0, "")
    worst_by_output: dict[str, float] = field(default_factory=dict)
    worst_final_pose: float = 0.0
    blobs_equal: int = 0
    uri_lines: list[str] = field(default_factory=list)
    xfail: list[str] = field(default_factory=list)


# Resource URIs given to fmi2Instantiate: (what, linux64 form, win64 form,
# mode), the paths filled in by uri_table(). Modes: "same": the FMU's
# warnings must be the same on both; "xfail": expected to differ until the
# url-crate resource parser (the Rust engineer's branch) is merged, reported
# as XFAIL, and as XPASS once it agrees; "info": platform-dependent by
# nature (e.g. a UNC host is valid on Windows only), printed, not compared.
XFAIL_WHY = "today's parser rejects a drive letter without slashes (expected to pass after the url-crate fix)"


def uri_table(lin_res: str, alias_res: str, win_res: str, z_res: str) -> list[tuple[str, str, str, str]]:
    q = lambda p: urllib.parse.quote(p, safe="/:")  # noqa: E731
    return [
        ("file:///<abs> (every run uses this one)", file_uri(lin_res), file_uri(win_res), "same"),
        ("file:/<abs>", "file:" + q(lin_res), "file:/" + q(win_res), "same"),
        ("file://localhost/<abs>", "file://localhost" + q(lin_res), "file://localhost/" + q(win_res), "same"),
        ("file:///Z:/... (Wine's Z: is /; Linux: via a symlink)", file_uri(alias_res), file_uri(z_res), "same"),
        ("file:///c:/... lower-case drive (Linux: file:///<abs>)", file_uri(lin_res),
         file_uri(win_res[0].lower() + win_res[1:]), "same"),
        ("file:C:/... drive letter, no slashes (RFC 8089 E.2; Linux: file:/<abs>)", "file:" + q(lin_res),
         "file:" + q(win_res), "same"),
        ("http: URI", "http://example.org/resources", "http://example.org/resources", "same"),
        ("empty string", "", "", "same"),
        ("file:relative/resources", "file:relative/resources", "file:relative/resources", "info"),
        ("file://server/share (a UNC path on Windows)", "file://server/share/resources",
         "file://server/share/resources", "info"),
        ("file:///tmp/%zz (bad escape; no drive on Windows)", "file:///tmp/%zz/resources",
         "file:///tmp/%zz/resources", "info"),
    ]


# Outputs whose largest magnitude over all runs stays below this (in SI
# units) are numerically zero: vy of these manoeuvres is rounding noise of
# order 1e-20 m/s. Their differences are measured against this floor.
SCALE_FLOOR = 1e-6
POSE = ("X", "Y", "psi")


def output_scales(lin: Records, win: Records, n_cols: int) -> list[float]:
    """Largest |value| of each column over every run on both platforms."""
    s = [0.0] * n_cols
    for rec in (lin, win):
        for rows in rec.rows.values():
            for row in rows:
                for j, b in enumerate(row[:n_cols]):
                    v = abs(as_float(b))
                    if v > s[j] and not math.isnan(v):
                        s[j] = v
    return [max(x, SCALE_FLOOR) for x in s]


def compare(lin: Records, win: Records, columns: list[str], rtol: float,
            uris: list[tuple[str, str, str, str]], names: tuple[str, str] = ("linux64", "win64")) -> Comparison:
    """Everything the two drivers recorded must agree.

    Real outputs: bitwise, or |a - b| <= rtol * max(|a|, |b|, S), S the
    output's largest magnitude over all runs (at least SCALE_FLOOR): a
    difference relative to the signal's own range, so that a value
    crossing zero is not compared with its own rounding noise. `names`: the
    two platforms, as the messages call them (tests/aarch64/ compares
    x86_64 with aarch64).
    """
    A, B = names
    c = Comparison()
    # Own checks of each driver.
    for name, rec in ((A, lin), (B, win)):
        for (case, label), verdict in rec.checks.items():
            if verdict != "ok":
                c.problems.append(f"{name} driver check failed: {case}: {label}")
    if set(lin.checks) != set(win.checks):
        c.problems.append(
            f"the drivers ran different checks: only {A} {sorted(set(lin.checks) - set(win.checks))}, "
            f"only {B} {sorted(set(win.checks) - set(lin.checks))}"
        )
    # Statuses and discrete results.
    for key in sorted(set(lin.stats) | set(win.stats)):
        a, b = lin.stats.get(key), win.stats.get(key)
        if a != b:
            c.problems.append(f"status {key[0]} {key[1]}: {A} {a}, {B} {b}")
    # Logger messages; the resource-URI cases (uriN) by their mode.
    for case in sorted(set(lin.logs) | set(win.logs)):
        if case.startswith("uri"):
            continue
        a, b = lin.logs.get(case, []), win.logs.get(case, [])
        for i in range(max(len(a), len(b))):
            x = a[i] if i < len(a) else "(none)"
            y = b[i] if i < len(b) else "(none)"
            if x != y:
                c.problems.append(f"log {case} #{i}: {A} {x!r}, {B} {y!r}")
                break
    warn = lambda msgs: "; ".join(m for m in msgs if "logAll" not in m) or "no warning"  # noqa: E731
    for i, (what, _, _, mode) in enumerate(uris):
        case = f"uri{i}"
        a = (lin.logs.get(case, []), lin.stats.get((case, "instance_is_null")))
        b = (win.logs.get(case, []), win.stats.get((case, "instance_is_null")))
        same = a == b
        if mode == "same":
            verdict = "same" if same else "DIFFERENT"
            if not same:
                c.problems.append(f"resource URI {what}: {A} {warn(a[0])!r}, {B} {warn(b[0])!r}")
        elif mode == "xfail":
            verdict = "XPASS (the fix is in: make this check 'same')" if same else f"XFAIL ({XFAIL_WHY})"
            c.xfail.append(f"{what}: {verdict}")
        else:
            verdict = "info, " + ("same" if same else "differs")
        c.uri_lines.append(f"    {what}: {verdict}: {A}: {warn(a[0])}"
                           + ("" if same else f" | {B}: {warn(b[0])}"))
    # Real outputs.
    if set(lin.rows) != set(win.rows):
        c.problems.append(f"runs differ: {A} {sorted(lin.rows)}, {B} {sorted(win.rows)}")
    scales = output_scales(lin, win, len(columns))
    pose = [columns.index(p) for p in POSE if p in columns]
    for case in sorted(set(lin.rows) & set(win.rows)):
        ra, rb = lin.rows[case], win.rows[case]
        if len(ra) != len(rb) or any(len(x) != len(y) for x, y in zip(ra, rb)):
            c.problems.append(f"{case}: {len(ra)} rows on {A}, {len(rb)} on {B} (or rows of other widths)")
            continue
        run_bitwise = True
        for ia, ib in zip(ra, rb):
            for j, (xa, xb) in enumerate(zip(ia, ib)):
                c.values += 1
                if xa == xb:
                    c.bitwise += 1
                    continue
                run_bitwise = False
                fa, fb = as_float(xa), as_float(xb)
                s = scales[j] if j < len(scales) else SCALE_FLOOR
                d = abs(fa - fb) / max(abs(fa), abs(fb), s) if not (math.isnan(fa) or math.isnan(fb)) else math.inf
                col = columns[j] if j < len(columns) else f"#{j}"
                where = f"{case} {col} at t = {as_float(ia[0]):g}: {A} {fa!r}, {B} {fb!r}"
                if d > c.worst[0]:
                    c.worst = (d, where)
                c.worst_by_output[col] = max(c.worst_by_output.get(col, 0.0), d)
                if d > rtol:
                    c.problems.append(f"difference {d:.3g} > {rtol:g}: {where}")
        if run_bitwise:
            c.runs_bitwise.append(case)
        # final pose of the run, value by value
        for j in pose:
            c.worst_final_pose = max(c.worst_final_pose, rel_diff(as_float(ra[-1][j]), as_float(rb[-1][j])))
        # serialized FMU state: bitwise equal wherever the run is
        if case in lin.blobs or case in win.blobs:
            same = lin.blobs.get(case) == win.blobs.get(case)
            c.blobs_equal += same
            if run_bitwise and not same:
                c.problems.append(f"{case}: outputs bitwise equal but the serialized FMU states differ")
    return c


# --- building and running ------------------------------------------------


def run(cmd: list[str], *, cwd: Path | None = None, env: dict | None = None, timeout: int = 600,
        what: str = "") -> subprocess.CompletedProcess:
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0 and what:
        raise SetupError(f"{what} failed (exit {p.returncode}): {' '.join(cmd)}\n{p.stdout}{p.stderr}")
    return p


def find_wine() -> str:
    for w in (os.environ.get("WINE", ""), "/usr/lib/wine/wine64", shutil.which("wine64") or "",
              shutil.which("wine") or ""):
        if w and os.access(w, os.X_OK):
            return w
    raise SetupError("no wine64 found (tools/win64/install-toolchain.sh installs it)")


def unzip(fmu: Path, dest: Path) -> None:
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)


def file_uri(posix_path: str) -> str:
    """file:///... of an absolute path (a Unix path, or C:/... for Windows)."""
    return "file:///" + urllib.parse.quote(posix_path.lstrip("/"), safe="/:")


def libm_differences(a: str, b: str) -> dict[str, tuple[int, int]]:
    """Per function: (results that differ, results) between two probe outputs."""
    out: dict[str, tuple[int, int]] = {}
    for la, lb in zip(a.splitlines(), b.splitlines()):
        fa, _, va = la.strip().partition(" ")
        _, _, vb = lb.strip().partition(" ")
        n, total = out.get(fa, (0, 0))
        out[fa] = (n + (va != vb), total + 1)
    return out


def columns_of(text: str) -> list[str]:
    for line in text.splitlines():
        if line.startswith("S - outputs "):
            return ["t"] + line.split(" ")[3:]
    return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", type=Path, required=True, help="an FMU with linux64 and win64 binaries")
    ap.add_argument("--work", type=Path, default=Path("target/win64/wine-test"),
                    help="scratch folder (drivers, Wine prefix, unzipped FMUs, records)")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--mingw", default="x86_64-w64-mingw32-gcc-posix")
    args = ap.parse_args(argv)
    t_start = time.monotonic()
    try:
        fmu = args.fmu.resolve()
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
        missing = [b for b in (LINUX_BIN, WIN_BIN) if b not in names]
        if missing:
            raise SetupError(f"{fmu} has no {', '.join(missing)} (build it with `make fmu-win64`)")
        work = args.work.resolve()
        win_dir = work / "win"  # driver.exe + the shim, nothing else: the DLL search starts here
        for d in (work, win_dir):
            d.mkdir(parents=True, exist_ok=True)
        src = HERE / "fmi2_driver.c"
        t0 = time.monotonic()
        run([args.cc, *CFLAGS, "-o", str(work / "driver-linux64"), str(src), "-ldl", "-lm"],
            what="gcc build of the driver")
        # -static: no libgcc/libwinpthread DLLs beside the driver.
        run([args.mingw, *CFLAGS, "-static", "-o", str(win_dir / "fmi2_driver.exe"), str(src)],
            what="mingw build of the driver")
        run([args.mingw, "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-o",
             str(win_dir / "bcryptprimitives.dll"), str(HERE / "shim" / "bcryptprimitives.c"), "-ladvapi32"],
            what="mingw build of the test-only ProcessPrng shim")
        run([args.cc, *CFLAGS, "-o", str(work / "libm_probe-linux64"), str(HERE / "libm_probe.c"), "-lm"],
            what="gcc build of the libm probe")
        run([args.mingw, *CFLAGS, "-static", "-o", str(win_dir / "libm_probe.exe"), str(HERE / "libm_probe.c")],
            what="mingw build of the libm probe")
        t_build = time.monotonic() - t0

        wine = find_wine()
        prefix = work / "wineprefix"
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        # No Mono/Gecko (they would offer a download), no debug chatter.
        env.update(WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
        t0 = time.monotonic()
        if not (prefix / "system.reg").exists():
            run([wine, "wineboot", "-i"], env=env, what="wineboot (new Wine prefix)", timeout=300)
        t_prefix = time.monotonic() - t0

        # The same FMU, unzipped twice: under Linux and on Wine's C: drive.
        lin_root = work / "tv linux" / "TrackedVehicle"
        win_root = prefix / "drive_c" / "tv wine" / "TrackedVehicle"
        unzip(fmu, lin_root)
        unzip(fmu, win_root)
        alias = work / "tv-alias"
        if alias.is_symlink() or alias.exists():
            alias.unlink()
        alias.symlink_to(lin_root)
        lin_res, win_res = f"{lin_root}/resources", "C:/tv wine/TrackedVehicle/resources"
        z_res = "Z:" + str(win_root) + "/resources"
        uris = uri_table(lin_res, f"{alias}/resources", win_res, z_res)
        lin_uris = [u[1] for u in uris]
        win_uris = [u[2] for u in uris]

        out_lin, out_win = work / "records-linux64.txt", work / "records-win64.txt"
        for f in (out_lin, out_win):
            f.unlink(missing_ok=True)
        t0 = time.monotonic()
        p_lin = run([str(work / "driver-linux64"), str(lin_root), str(out_lin), *lin_uris])
        t_lin = time.monotonic() - t0
        t0 = time.monotonic()
        p_win = run([wine, str(win_dir / "fmi2_driver.exe"), "C:\\tv wine\\TrackedVehicle",
                     "Z:" + str(out_win).replace("/", "\\"), *win_uris], cwd=win_dir, env=env)
        t_win = time.monotonic() - t0
        probe_lin = run([str(work / "libm_probe-linux64")], what="libm probe (linux64)").stdout
        probe_win = run([wine, str(win_dir / "libm_probe.exe")], cwd=win_dir, env=env,
                        what="libm probe (win64)").stdout
        # Ends this prefix's wineserver now (it would linger for a few seconds).
        wineserver = Path(wine).with_name("wineserver")
        if wineserver.exists():
            run([str(wineserver), "-k"], env=env)
        for name, p, f in (("linux64", p_lin, out_lin), ("win64", p_win, out_win)):
            if p.returncode not in (0, 1) or not f.exists():
                raise SetupError(f"{name} driver exit {p.returncode}:\n{p.stdout}{p.stderr}")
        text_lin, text_win = out_lin.read_text(), out_win.read_text()
    except (SetupError, OSError, zipfile.BadZipFile, subprocess.TimeoutExpired) as e:
        print(f"wine test: error: {e}", file=sys.stderr)
        return 2

    libm = libm_differences(probe_lin, probe_win)
    lin, win = parse(text_lin), parse(text_win)
    c = compare(lin, win, columns_of(text_lin), args.rtol, uris)
    n_runs = len(lin.rows)
    lines = [
        f"wine test: {fmu.name}: linux64 (native) vs win64 ({Path(wine).name}, "
        f"{run([wine, '--version'], env=env).stdout.strip()})",
        f"  timings: drivers built {t_build:.1f} s, Wine prefix {t_prefix:.1f} s, "
        f"linux64 run {t_lin:.2f} s, win64 run {t_win:.2f} s, total {time.monotonic() - t_start:.1f} s",
        f"  runs: {n_runs} ({', '.join(sorted(lin.rows))})",
        f"  Real outputs compared: {c.values}, bitwise equal: {c.bitwise} "
        f"({100.0 * c.bitwise / max(c.values, 1):.2f} %); runs bitwise equal: {len(c.runs_bitwise)} of "
        f"{n_runs} ({', '.join(c.runs_bitwise) or 'none'})",
        "  largest difference (relative to the output's range): "
        + (f"{c.worst[0]:.3g} ({c.worst[1]})" if c.worst[0] else "0 (all bitwise equal)"),
        "  largest difference by output: "
        + (", ".join(f"{k} {v:.2g}" for k, v in c.worst_by_output.items()) or "none"),
        f"  largest relative difference of a final X, Y, psi: {c.worst_final_pose:.3g}",
        f"  serialized FMU states at 5 s bitwise equal: {c.blobs_equal} of {len(lin.blobs)}",
        "  C maths libraries (tests/wine/libm_probe.c), results that differ in the last bit: "
        + ", ".join(f"{f} {n} of {total}" for f, (n, total) in libm.items()),
        f"  statuses compared: {len(set(lin.stats) | set(win.stats))}, logger messages: "
        f"{sum(map(len, lin.logs.values()))} (linux64) / {sum(map(len, win.logs.values()))} (win64), "
        f"driver checks: {len(lin.checks)} + {len(win.checks)}",
        "  fmi2Instantiate warnings on the resource location (the URI shown as <URI>):",
        *c.uri_lines,
    ]
    if c.problems:
        lines.append(f"  FAILED: {len(c.problems)} problem(s):")
        lines += [f"    {p}" for p in c.problems[:40]]
        if len(c.problems) > 40:
            lines.append(f"    ... and {len(c.problems) - 40} more")
    else:
        lines.append(f"  PASSED: win64 under Wine agrees with linux64 (rtol {args.rtol:g})")
    lines += [f"  expected to fail until merged: {x}" for x in c.xfail]
    report = "\n".join(lines)
    print(report)
    (work / "report.txt").write_text(report + "\n")
    return 1 if c.problems else 0


if __name__ == "__main__":
    sys.exit(main())
