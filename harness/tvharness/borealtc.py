"""BorealTC runs (real data, CC0; see ../shared/data/borealtc/SOURCE.md) in the experiment format.

``tvharness import borealtc IMU_CSV PRO_CSV --out FILE.json`` converts one run: a
``tvharness-experiment/1`` metadata file that points at the two CSV files (paths
relative to it), or with ``--copy`` at converted copies written next to it (the IMU at
its full 100 Hz with fewer digits and without the unused gyro x/y columns, optionally
cut to ``--window T0 T1``; every change is recorded in the metadata's provenance).

What the importer decides, and records in ``provenance.import``:

- **Time offset** of the wheel log (``files.pro.time_offset``): the lag of the gyro
  behind the track-speed difference, by cross-correlation (:mod:`tvharness.timing`;
  over ``--window`` when one is given: on a long run the clocks may drift), when it is
  identifiable; otherwise 0, with the reason (a straight run, one steady pivot turn, a
  weak or flat peak). Drifting clocks are noted.
- **Reconstruction** for a run that starts moving (most BorealTC runs do): no rest
  window at the start (``at_rest: false``; the accelerometer's levelling and bias come
  from the mean over the run, whose start and end speeds are about equal), the gyro
  bias from a standstill in the run (both wheels at 0 for at least
  :data:`STANDSTILL_S` s, the IMU quiet) when there is one, else none (a whole-run mean
  would remove the real net turning). A run that does start at rest gets its rest
  window. What ``stationary: "auto"`` would have found is checked against the wheel
  log and reported (it finds "rest" while the wheels turn on most of these runs).
- **Vehicle**: the Husky parameters below, the terrain's guesses, the shear-displacement
  lateral law (``lateral_law = 1``: no yaw dead zone), ``V0`` from the first wheel speeds.

The Clearpath Husky A200 (skid-steer: the model's wheel contact, two wheels per side). Sources, and which values are guesses:

- ``m`` = 50 kg: SOURCE.md ("about 50 kg");
- ``r`` = 0.165 m: the wheel radius, SOURCE.md (it only converts the logged surface
  speeds to rad/s: any value gives the same surface speeds);
- ``b`` = 0.2775 m: half the 0.555 m track width, SOURCE.md;
- ``l`` = 0.256 m: half the 0.512 m wheelbase (SOURCE.md: "about 0.51 m");
- ``contact`` = 1, ``n_wheels`` = 2, ``a_w`` = 0.05 m: the wheel contact (docs/model.md eqs
  (28)-(31)): two wheels per side at +-l; the 0.33-m tyre's patch length on hard ground is a
  **guess** (5 cm: a few per cent of its circumference);
- ``I`` = 5.95 kg m^2: **guess**, a uniform 0.99 x 0.67 m box of 50 kg, m (L^2 + W^2) / 12;
- ``A`` = 0.05 m^2: **guess** (F_max = A c + m g tan(phi) barely depends on it);
- drivetrain (docs/model.md eqs (24)-(27); Clearpath's Husky A200 user manual: 24 V battery,
  motors rated 8 A continuous, 400 W drive power, 1.0 m/s top speed): ``gear_ratio`` = 1 (the
  gearbox ratio is not published: with G = 1, ``k_t`` is the torque constant at the wheel;
  only k_t G eta is identifiable anyway), ``k_t`` = 3.2 N m/A (**derived**: the back-EMF at
  the 6.06 rad/s top speed must stay under the 24 V, k_t G <= 3.96 V s/rad; 0.8 of it for the
  controller's headroom), ``eta_gear`` = 0.8, ``R_a`` = 0.3 ohm, ``I_0`` = 1.5 A (**guesses**:
  the 2-3 A both motors draw driving straight on asphalt, where rolling resistance needs
  about 0.3 A), ``tau_c`` = ``b_v`` = 0 (folded into I_0: no current rise with speed in the
  logs);
- ``mu_x``, ``mu_y``, ``phi``, ``k``, ``k_y`` per terrain (:data:`TERRAINS`): the medians of
  the calibration's priors, which give their literature sources
  (harness/tvharness/calibrate/priors.toml); what the calibration is for.
- the current log: amperes without a direction (:data:`CURRENT_SENSE`: every value is
  >= 0, reversing and braking included).

There is no ground-truth pose: the runs are compared on yaw rate, heading (the
integrated gyro), accelerations and motor currents; they are report-only (no gate).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from . import scratch, textio
from .errors import InputError
from .experiment import FORMAT
from .imu import detect_stationary
from .outdir import check_parent
from .timing import TimeMap, estimate_lag, estimate_time_map

#: the two runs of the `borealtc` command (report only)
RUNS = {
    "borealtc_asphalt": ("ASPHALT", "00"),
    "borealtc_sandy_loam": ("SANDY_LOAM", "01"),
}
HUSKY = {"m": 50.0, "r": 0.165, "b": 0.2775, "l": 0.256, "I": 5.95, "A": 0.05,
         "lateral_law": 1,
         # wheel contact (docs/model.md eqs (28)-(31)): 2 wheels per side at +-l, 5-cm patches
         "contact": 1, "n_wheels": 2, "a_w": 0.05,
         # drivetrain (docs/model.md eqs (24)-(27)): G = 1, so k_t is the torque constant at the wheel
         "gear_ratio": 1.0, "k_t": 3.2, "eta_gear": 0.8, "R_a": 0.3, "I_0": 1.5, "tau_c": 0.0, "b_v": 0.0}
#: per-terrain guesses, the medians of the calibration's priors (harness/tvharness/calibrate/priors.toml,
#: with their sources): rolling resistance mu_x, lateral friction mu_y, friction angle phi [rad], shear
#: moduli k, k_y [m]
TERRAINS = {
    "ASPHALT": {"mu_x": 0.02, "mu_y": 0.75, "phi": 0.70, "k": 0.015, "k_y": 0.015},
    "FLOORING": {"mu_x": 0.02, "mu_y": 0.50, "phi": 0.54, "k": 0.015, "k_y": 0.015},
    "ICE": {"mu_x": 0.015, "mu_y": 0.10, "phi": 0.10, "k": 0.01, "k_y": 0.01},
    "SANDY_LOAM": {"mu_x": 0.08, "mu_y": 0.50, "phi": 0.50, "k": 0.025, "k_y": 0.025},
    "SNOW": {"mu_x": 0.05, "mu_y": 0.20, "phi": 0.35, "k": 0.02, "k_y": 0.02},
}
#: what BorealTC's current log measures of the armature currents (tvharness.currents): amperes
#: without a direction (every logged current is >= 0, reversing and braking included)
CURRENT_SENSE = "magnitude"
CITATION = ("LaRocque, Guimont-Martin, Duclos, Giguère, Pomerleau: \"Proprioception Is All You Need: "
            "Terrain Classification for Boreal Forests\", 2024, arXiv:2403.16877")
IMU_COLUMNS = ("time", "wx", "wy", "wz", "ax", "ay", "az")
PRO_COLUMNS = ("time", "curL", "curR", "velL", "velR")
#: a standstill: both wheels at 0 for at least this long (s); the IMU inside it gives the gyro bias
STANDSTILL_S = 1.5
#: the IMU's yaw rate must be this quiet (std, rad/s) over a standstill
STANDSTILL_GYRO_STD = 0.02
#: --copy: digits kept per column
COPY_FORMAT = {"time": "%.2f", "wz": "%.5f", "ax": "%.4f", "ay": "%.4f", "az": "%.4f",
               "ptime": "%.6f", "curL": "%.2f", "curR": "%.2f", "velL": "%.6f", "velR": "%.6f"}


#: the converted copies of BorealTC runs this repository ships (data/borealtc, SOURCE.md there)
SHIPPED = Path(__file__).resolve().parents[2] / "data" / "borealtc"


def default_data_dir() -> Path | None:
    """The BorealTC dataset's folder (with ``ASPHALT/``, ``SANDY_LOAM/``, ...) named by
    ``$TV_BOREALTC``, or None: nothing outside the repository is looked for by default."""
    return Path(os.environ["TV_BOREALTC"]) if os.environ.get("TV_BOREALTC") else None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_log(path, columns) -> dict:
    """A BorealTC CSV as ``{column: array}``; InputError naming the file, and the line and
    column of a bad cell, when it is not one (:mod:`tvharness.textio`: UTF-8 with or without
    a byte-order mark, blank lines at the end ignored)."""
    path = Path(path)
    rows = textio.csv_rows(path, textio.read_text(path, "log"))
    if not rows or not any(c.strip() for c in rows[0][1]):
        raise InputError(f"{path}: empty file")
    header = [c.strip() for c in rows[0][1]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}: not a BorealTC {'IMU' if 'wz' in columns else 'wheel (pro)'} log: "
                         f"missing column(s) {', '.join(missing)} (header: {', '.join(header)})")
    idx = [header.index(c) for c in columns]
    data = np.empty((len(rows) - 1, len(columns)))
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{path}:{line}: the row has {len(row)} cells, the header {len(header)}")
        for k, j in enumerate(idx):
            cell = row[j].strip()
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{path}:{line}:{j + 1}: not a number: {cell[:40]!r} (column '{header[j]}')") \
                    from None
            if not math.isfinite(v):
                raise InputError(f"{path}:{line}:{j + 1}: NaN or infinite value {cell!r} (column '{header[j]}')")
            data[i, k] = v
    if len(data) < 2:
        raise InputError(f"{path}: fewer than 2 data rows")
    if np.any(np.diff(data[:, 0]) <= 0):
        k = int(np.nonzero(np.diff(data[:, 0]) <= 0)[0][0])
        raise InputError(f"{path}:{rows[k + 2][0]}: the time column does not increase")
    return {c: data[:, j] for j, c in enumerate(columns)}


#: the fewest samples of a run: the IMU's (2 s at 100 Hz) and the wheel log's
MIN_IMU_ROWS, MIN_PRO_ROWS = 200, 10
#: a log whose median time step is at least this long (s) is not a BorealTC log in seconds
SLOW_STEP_S = 1.0
#: the largest time step between two rows of a log (s): beyond it a time cell is damaged
MAX_GAP_S = 3600.0
#: the logs must share at least this share of the shorter one's time span
MIN_OVERLAP = 0.5


def check_clocks(imu: dict, pro: dict, paths, force: bool = False) -> list[str]:
    """The two logs' clocks: enough rows (always), then seconds (not milliseconds), one time
    origin, overlapping spans; a clock that looks wrong is an InputError unless ``force``
    (then the list of what looked wrong, for warnings)."""
    for log, n_min, p in ((imu, MIN_IMU_ROWS, paths[0]), (pro, MIN_PRO_ROWS, paths[1])):
        if len(log["time"]) < n_min:
            raise InputError(f"{p}: {len(log['time'])} rows; a run needs at least {MIN_IMU_ROWS} IMU and "
                             f"{MIN_PRO_ROWS} wheel-log rows")
    for log, p in ((imu, paths[0]), (pro, paths[1])):
        steps = np.diff(log["time"])
        k = int(np.argmax(np.abs(steps)))
        if abs(steps[k]) > MAX_GAP_S:  # never forced: the grids over the span would not fit in memory
            raise InputError(f"{p}: the time jumps by {steps[k]:.6g} s between rows {k + 1} and {k + 2} of the "
                             f"data (more than {MAX_GAP_S:g} s): a damaged time cell? (nothing written)")
    doubts = []
    for log, p in ((imu, paths[0]), (pro, paths[1])):
        dt = float(np.median(np.diff(log["time"])))
        if dt >= SLOW_STEP_S:
            doubts.append(f"{p}: the time steps by {dt:g} s (median): the BorealTC logs are in seconds at 100 Hz "
                          "(IMU) and about 6.5 Hz (wheels); milliseconds?")
    (i0, i1), (p0, p1) = (imu["time"][[0, -1]]), (pro["time"][[0, -1]])
    overlap = min(i1, p1) - max(i0, p0)
    shorter = min(i1 - i0, p1 - p0)
    if overlap < MIN_OVERLAP * shorter:
        how = ("one clock is epoch seconds, the other relative?" if max(abs(i0), abs(p0)) > 1e8 > min(abs(i0), abs(p0))
               else "two runs?")
        doubts.append(f"the logs do not overlap in time (IMU {i0:.12g} to {i1:.12g} s, wheels {p0:.12g} to {p1:.12g} s, "
                      f"{max(0.0, overlap):.3g} s in common): {how}")
    if doubts and not force:
        raise InputError("; ".join(doubts) + " (nothing written; --force imports the logs as they are)")
    return doubts


def find_standstills(t, vL, vR, min_s=STANDSTILL_S) -> list[tuple[float, float]]:
    """Intervals (t0, t1) in which both wheel speeds are 0 for at least ``min_s`` seconds."""
    still = (np.abs(vL) < 1e-6) & (np.abs(vR) < 1e-6)
    out, i, n = [], 0, len(t)
    while i < n:
        if still[i]:
            j = i
            while j + 1 < n and still[j + 1]:
                j += 1
            if t[j] - t[i] >= min_s:
                out.append((float(t[i]), float(t[j])))
            i = j + 1
        else:
            i += 1
    return out


def gyro_bias(imu_t, wz, standstills, margin=0.3):
    """(bias, window) from the first quiet standstill (the IMU's times), or (None, None)."""
    for a, b in standstills:
        s = (imu_t >= a + margin) & (imu_t <= b - margin)
        if np.count_nonzero(s) >= 50 and float(np.std(wz[s])) < STANDSTILL_GYRO_STD:
            return float(np.mean(wz[s])), (a + margin, b - margin)
    return None, None


def _guess_terrain(imu_csv: Path) -> str | None:
    name = imu_csv.resolve().parent.name.upper()
    return name if name in TERRAINS else None


def _run_index(imu_csv: Path) -> str:
    stem = imu_csv.stem
    return stem.split("_", 1)[1] if stem.startswith("imu_") and "_" in stem else stem


def import_run(imu_csv, pro_csv, out, *, name=None, terrain=None, copy=False, window=None,
               time_offset="auto", clock="map", force=False, note=None, imu_decimate=1) -> dict:
    """Convert one BorealTC run (see the module doc); returns what was decided
    (``{"metadata": path, "lag": LagEstimate, "time_offset": s, "time_map": TimeMap, ...}``).
    ``clock``: ``"map"`` (the wheel log's drifting clock as a time map where it is
    identifiable, default) or ``"offset"`` (one constant offset). ``imu_decimate``: with
    ``copy``, the IMU copy keeps the mean of every ``imu_decimate`` consecutive samples
    (100 Hz -> 50 Hz with 2: half the size; the comparisons low-pass the IMU at 2 Hz).
    InputError on bad input (the files, the window, an ``out`` that would overwrite
    something)."""
    if not (isinstance(imu_decimate, int) and not isinstance(imu_decimate, bool) and 1 <= imu_decimate <= 10):
        raise InputError(f"--imu-decimate must be an integer from 1 to 10, got {imu_decimate!r}")
    if imu_decimate > 1 and not copy:
        raise InputError("--imu-decimate needs --copy (the originals are never changed)")
    if clock not in ("map", "offset"):
        raise InputError(f"--clock must be 'map' or 'offset', got {clock!r}")
    imu_csv, pro_csv, out = Path(imu_csv), Path(pro_csv), Path(out)
    for p in (imu_csv, pro_csv):
        if not p.is_file():
            raise InputError(f"{p}: no such file")
    if out.suffix.lower() not in (".json",):
        raise InputError(f"--out {out}: the metadata file must end in .json")
    if out.resolve() in (imu_csv.resolve(), pro_csv.resolve()):
        raise InputError(f"--out {out}: is an input file")
    terrain = (terrain or _guess_terrain(imu_csv) or "").upper()
    if terrain not in TERRAINS:
        raise InputError(f"unknown terrain {terrain or '(none: the folder name is not one)'}: give --terrain "
                         f"{'|'.join(TERRAINS)}")
    imu = read_log(imu_csv, IMU_COLUMNS)
    pro = read_log(pro_csv, PRO_COLUMNS)
    doubts = check_clocks(imu, pro, (imu_csv, pro_csv), force)
    idx = _run_index(imu_csv)
    if not name:
        name = f"borealtc_{terrain.lower()}_{idx}"
        if window is not None:
            name += f"_{float(window[0]):g}-{float(window[1]):g}s"
    lag, offset, tmap = wheel_clock(pro, imu, window=window, time_offset=time_offset, clock=clock)
    t_pro = tmap.apply(pro["time"]) + offset  # the wheel log on the IMU's clock
    keep_i, keep_p = _keep(window, copy, imu, t_pro)
    ti, tp = imu["time"][keep_i], t_pro[keep_p]
    vL, vR = pro["velL"][keep_p], pro["velR"][keep_p]
    rc = reconstruction_settings(ti, tp, vL, vR, {c: imu[c][keep_i] for c in ("ax", "ay", "az", "wz")})
    out = out.absolute()
    check_parent(out)
    targets, imu_out, pro_out = _targets(out, imu_csv, pro_csv, copy, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    if copy:
        _write_copies(imu_out, pro_out, imu, pro, keep_i, keep_p, imu_decimate)
    params = {**HUSKY, **TERRAINS[terrain], "V0": round(0.5 * (float(vL[0]) + float(vR[0])), 6)}
    meta = _metadata(name, terrain, idx, note, params, imu_csv, pro_csv, copy, window, (offset, tmap), time_offset,
                     lag, rc, os.path.relpath(imu_out, out.parent), os.path.relpath(pro_out, out.parent),
                     imu_decimate=imu_decimate)
    tmp = scratch.sibling(out)
    try:
        textio.write_json(tmp, meta, indent=2)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"metadata": out, "name": name, "lag": lag, "time_offset": offset, "time_map": tmap, "gyro_bias": rc["bias"],
            "auto_check": rc["auto_check"], "reconstruction": rc["note"], "duration": float(ti[-1] - ti[0]),
            "files": targets, "doubts": doubts}


def wheel_clock(pro, imu, *, window=None, time_offset="auto", clock="map"):
    """``(lag, offset, TimeMap)``: the wheel log's clock against the IMU's (``pro``: ``time``,
    ``velL``, ``velR``; ``imu``: ``time``, ``wz``), as every importer decides it (see the
    module doc): the lag on the window when there is one (clocks may drift over a long run),
    the time map with ``clock="map"`` where it has two knots or more (then the offset is 0:
    the map carries it), else one offset."""
    win = None if window is None else (float(window[0]), float(window[1]))
    lag = estimate_lag(pro["time"], pro["velR"] - pro["velL"], imu["time"], imu["wz"], window=win)
    offset = _offset(time_offset, lag, imu, pro)
    tmap = TimeMap([], "not used")
    if time_offset == "auto" and clock == "map":
        tmap = estimate_time_map(pro["time"], pro["velR"] - pro["velL"], imu["time"], imu["wz"], window=win)
        if len(tmap.knots) >= 2:
            offset = 0.0      # the map carries the whole offset
        else:
            tmap = TimeMap([], tmap.how + "; one offset instead", tmap.windows)
    return lag, offset, tmap


def _offset(time_offset, lag, imu, pro) -> float:
    """The wheel log's time offset: the estimated lag (``"auto"``, 0 when not identifiable)
    or the number given; shorter than the run."""
    if time_offset == "auto":
        offset = round(lag.lag, 2) if lag.identifiable else 0.0
    else:
        try:
            offset = float(time_offset)
        except (TypeError, ValueError):
            raise InputError(f"--time-offset must be 'auto' or a number of seconds, got {time_offset!r}") from None
        if not math.isfinite(offset):
            raise InputError(f"--time-offset must be finite, got {time_offset!r}")
    span = float(min(imu["time"][-1] - imu["time"][0], pro["time"][-1] - pro["time"][0]))
    if abs(offset) >= span:
        raise InputError(f"--time-offset {offset:g} s is as long as the run ({span:g} s)")
    return offset


def _keep(window, copy, imu, t_pro):
    """The IMU and wheel-log rows kept: the window (the IMU's clock), or all."""
    if window is None:
        return np.ones(len(imu["time"]), bool), np.ones(len(t_pro), bool)
    w0, w1 = float(window[0]), float(window[1])
    if not (math.isfinite(w0) and math.isfinite(w1) and w0 < w1):
        raise InputError(f"--window {w0:g} {w1:g}: T0 must be before T1")
    keep_i = (imu["time"] >= w0) & (imu["time"] <= w1)
    keep_p = (t_pro >= w0 - 0.2) & (t_pro <= w1 + 0.2)
    if np.count_nonzero(keep_i) < 200 or np.count_nonzero(keep_p) < 10:
        raise InputError(f"--window {w0:g} {w1:g}: holds {np.count_nonzero(keep_i)} IMU and "
                         f"{np.count_nonzero(keep_p)} wheel samples (the IMU runs {imu['time'][0]:g} to "
                         f"{imu['time'][-1]:g} s); at least 200 and 10 are needed")
    if not copy:
        raise InputError("--window needs --copy (the window is cut out of copies of the files)")
    return keep_i, keep_p


def reconstruction_settings(ti, tp, vL, vR, imu) -> dict:
    """The reconstruction section for the run (see the module doc), the gyro bias, the
    standstills, the check of what ``stationary: "auto"`` would find, and a note."""
    stills = find_standstills(tp, vL, vR)
    bias, bias_win = gyro_bias(ti, imu["wz"], stills)
    starts_at_rest = bool(stills) and stills[0][0] <= tp[0] + 1e-9 and stills[0][1] - stills[0][0] >= 1.0
    auto = detect_stationary(ti, [imu["ax"], imu["ay"], imu["az"]], imu["wz"])
    moving = _moving_in(tp, vL, vR, *auto)
    auto_check = {"window_s": [round(auto[0], 3), round(auto[1], 3)],
                  "tracks_moving_s": round(moving, 3),
                  "verdict": ("rest while the wheels turn: not used" if moving > 0.25 else "consistent with the wheels")}
    if starts_at_rest:
        a, b = stills[0]
        recon = {"method": "gyro", "stationary": [round(float(ti[0]), 3), round(b - 0.3, 3)],
                 "lowpass_hz": 2.0, "end_at_rest": False, "gyro_bias": "stationary"}
        note = f"the run starts at rest ({a:g} to {b:g} s in the wheel log): rest window, bias from it"
    else:
        recon = {"method": "gyro", "stationary": [round(float(ti[0]), 3), round(float(ti[-1]), 3)],
                 "at_rest": False, "lowpass_hz": 2.0, "end_at_rest": False,
                 "gyro_bias": round(bias, 6) if bias is not None else "none"}
        note = ("the run starts moving: no rest window (levelling and accelerometer bias from the mean "
                "over the run); gyro bias " + (f"{bias:.5f} rad/s from the standstill {bias_win[0]:.2f} to "
                                             f"{bias_win[1]:.2f} s" if bias is not None else
                                             "not removed (no standstill of "
                                             f"{STANDSTILL_S:g} s in the run)"))
    return {"recon": recon, "note": note, "bias": bias, "auto_check": auto_check, "stills": stills}


def _targets(out: Path, imu_csv: Path, pro_csv: Path, copy: bool, force: bool):
    """``(files written, IMU file, wheel file)``; InputError when one would overwrite an input
    or a file that is not an earlier import of this run (without ``force``)."""
    folder = out.parent
    if copy:
        stem = out.name[:-len(".json")]
        imu_out, pro_out = folder / f"{stem}.imu.csv", folder / f"{stem}.pro.csv"
        targets = [out, imu_out, pro_out]
    else:
        imu_out, pro_out = imu_csv.absolute(), pro_csv.absolute()
        targets = [out]
    for t in targets:
        if t.resolve() in (imu_csv.resolve(), pro_csv.resolve()):
            raise InputError(f"--out {out}: would overwrite the input {t}")
        if t.exists() and not force and not _is_import(t, out):
            raise InputError(f"{t}: exists (and is not an earlier import of this run); remove it or use --force")
    return targets, imu_out, pro_out


def _write_copies(imu_out, pro_out, imu, pro, keep_i, keep_p, decimate=1) -> None:
    cols = [imu[c][keep_i] for c in ("time", "wz", "ax", "ay", "az")]
    fmts = [COPY_FORMAT[c] for c in ("time", "wz", "ax", "ay", "az")]
    if decimate > 1:
        n = len(cols[0]) // decimate * decimate
        cols = [c[:n].reshape(-1, decimate).mean(axis=1) for c in cols]
        fmts[0] = "%.3f"
    _write_csv(imu_out, ["time", "wz", "ax", "ay", "az"], cols, fmts)
    # the copy keeps the wheel log's own clock (the offset stays in the metadata)
    _write_csv(pro_out, ["time", "curL", "curR", "velL", "velR"],
               [pro["time"][keep_p]] + [pro[c][keep_p] for c in ("curL", "curR", "velL", "velR")],
               [COPY_FORMAT["ptime"]] + [COPY_FORMAT[c] for c in ("curL", "curR", "velL", "velR")])


def _metadata(name, terrain, idx, note, params, imu_csv, pro_csv, copy, window, clock, time_offset, lag, rc,
              imu_rel, pro_rel, imu_decimate=1) -> dict:
    """The experiment metadata (``tvharness-experiment/1``) of an imported run; ``clock``:
    ``(offset, TimeMap)`` of the wheel log."""
    offset, tmap = clock
    pro_file = {"path": pro_rel, "units": {"time": "s", "curL": "A", "curR": "A", "velL": "m/s", "velR": "m/s"},
                "time_offset": offset}
    if tmap.knots:
        pro_file["time_map"] = tmap.as_list()
    how = ("estimated time map (drifting clock)" if tmap.knots else
           "estimated lag" if time_offset == "auto" and lag.identifiable else
           "lag not identifiable: 0" if time_offset == "auto" else "given")
    decimate = imu_decimate
    conversion = ("copied: IMU columns time, wz, ax, ay, az (gyro x/y dropped: unused), "
                  + (f"the mean of every {decimate} samples ({100 // decimate} Hz), time to 0.001 s, "
                     if decimate > 1 else "time to 0.01 s, ")
                  + "gyro to 1e-5 rad/s, accelerations to 1e-4 m/s^2; wheel log unchanged but "
                  "for digits (time 1e-6 s, speeds 1e-6 m/s, currents 0.01 A)" if copy else
                  "none: the metadata points at the original files")
    if window is not None:
        conversion += f"; cut to {window[0]:g} to {window[1]:g} s of the IMU clock (times as recorded)"
    imu_units = ({"time": "s", "wz": "rad/s", "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2"} if copy else
                 {"time": "s", "wx": "rad/s", "wy": "rad/s", "wz": "rad/s", "ax": "m/s^2", "ay": "m/s^2",
                  "az": "m/s^2"})
    return {
        "format": FORMAT, "name": name,
        "manoeuvre": f"teleoperated drive on {terrain.lower().replace('_', ' ')}",
        "description": (f"BorealTC run {terrain}/{idx}: Clearpath Husky A200, 100 Hz IMU and about 6.5 Hz wheel "
                        "log (speeds, motor currents). No ground-truth pose: compared on yaw rate, heading "
                        "(integrated gyro), accelerations and motor currents." + (f" {note}" if note else "")),
        "vehicle": {"name": "Clearpath Husky A200 (skid-steer)", "parameters": params,
                    "note": "sources and guesses: tvharness/borealtc.py (I, A, k, k_y, mu_x, mu_y, phi are guesses)"},
        "provenance": {
            "kind": "real", "recorded_by": "LaRocque et al., BorealTC dataset (Université Laval, Norlab)",
            "licence": "CC0-1.0", "source": f"github.com/norlab-ulaval/BorealTC data/borealtc/{terrain}",
            "citation": CITATION, "terrain": terrain,
            "original_files": {imu_csv.name: _sha256(imu_csv), pro_csv.name: _sha256(pro_csv)},
            "conversion": conversion,
            "import": {
                "command": "tvharness import borealtc", "time_offset_s": offset,
                "time_offset_how": how,
                "time_map": {"how": tmap.how, "knots": tmap.as_list(), "drift_s": round(tmap.drift, 3),
                             "windows": [[round(c, 2), round(lg, 3), round(cr, 3)] for c, lg, cr in tmap.windows]},
                "lag": lag.as_dict(), "reconstruction": rc["note"],
                "stationary_auto_check": rc["auto_check"],
                "standstills_s": [[round(a, 3), round(b, 3)] for a, b in rc["stills"]],
            },
        },
        "files": {
            "imu": {"path": imu_rel, "units": imu_units},
            "pro": pro_file,
        },
        "inputs": {"file": "pro", "time": "time", "left": "velL", "right": "velR", "source": "measured",
                   "interpolation": "linear"},
        "imu": {"file": "imu", "time": "time", "ax": "ax", "ay": "ay", "az": "az", "gz": "wz",
                "gravity": "included"},
        "currents": {"file": "pro", "time": "time", "left": "curL", "right": "curR", "sense": CURRENT_SENSE},
        "trajectory": "none",
        "reconstruction": rc["recon"],
        "acceptance": {"gate": False, "rationale": "report only: real run without a ground-truth pose"},
    }


def _moving_in(t, vL, vR, a, b) -> float:
    """Seconds of [a, b] in which a wheel turns (the wheel log interpolated linearly)."""
    g = np.linspace(a, b, max(2, int((b - a) / 0.01)))
    u = np.maximum(np.abs(np.interp(g, t, vL)), np.abs(np.interp(g, t, vR)))
    return float(np.count_nonzero(u > 0.01)) * (b - a) / len(g)


def _is_import(path: Path, out: Path) -> bool:
    """An earlier import's file: the metadata (by its provenance) or one of its copies."""
    meta = out
    try:
        m = json.loads(meta.read_text(encoding="utf-8"))
        ok = m.get("provenance", {}).get("import", {}).get("command") == "tvharness import borealtc"
    except (OSError, ValueError, AttributeError):
        return False
    if not ok:
        return False
    if path == out:
        return True
    return any(Path(meta.parent, f.get("path", "")).resolve() == path.resolve()
               for f in m.get("files", {}).values() if isinstance(f, dict))


def _write_csv(path: Path, header, cols, fmts):
    scratch.clean_siblings(path.parent, path.name)
    tmp = scratch.sibling(path)  # this process's: a killed import's is removed by the next one
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        f.write(",".join(header) + "\n")
        for row in zip(*cols):
            f.write(",".join(fm % v for fm, v in zip(fmts, row)) + "\n")
    os.replace(tmp, path)


def write_metadata(data_dir, out_dir) -> list[Path]:
    """Metadata for the two runs of the ``borealtc`` command (:data:`RUNS`) in ``out_dir``."""
    data_dir, out_dir = Path(data_dir).resolve(), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (folder, idx) in RUNS.items():
        r = import_run(data_dir / folder / f"imu_{idx}.csv", data_dir / folder / f"pro_{idx}.csv",
                       out_dir / f"{name}.json", name=name, terrain=folder, force=True)
        paths.append(r["metadata"])
    return paths
