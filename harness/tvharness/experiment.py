"""The recorded-experiment format ``tvharness-experiment/1`` and its loader.

An experiment is a metadata file (JSON or TOML) plus one or more CSV files.  The
metadata says what the run is, where it came from, the unit of every CSV column,
which columns are the inputs and measurements, and the acceptance thresholds.
Paths are relative to the metadata file, so measurement files may live anywhere.
See docs/harness.md for the full description; :func:`load_experiment` is the API.

Every problem is raised as :class:`~tvharness.errors.ExperimentError` naming
file, line and column.  What is suspicious but may be right (a time column that
looks like milliseconds declared as seconds, samples outside the inputs' time span,
an unknown key with ``unknown_keys="warn"``) is a warning in ``Experiment.warnings``,
each one ``file:line:column: text``.

The vehicle parameters are checked in two steps: their types at load (a number or
true/false), their names, types and ranges against the FMU's own modelDescription as
soon as the FMU is known (:func:`check_parameters`, or ``load_experiment(path,
fmu=...)``), before anything runs or is written.
"""
from __future__ import annotations

import difflib
import errno
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import textio
from .errors import ExperimentError
from .fmu.variables import Variable, parameters
from .refmodel import PAPER_PARAMETERS
from .currents import SENSES
from .timing import TimeMap, check_time_map
from .units import ROLE_DIMENSIONS, UNITS, lookup

FORMAT = "tvharness-experiment/1"
METADATA_SUFFIXES = (".json", ".toml")

#: the reference model's options (tvharness.refmodel): checked like the FMU's parameters
#: when experiments run on that model (``--reference-model``); its Real parameters are
#: :data:`tvharness.refmodel.PAPER_PARAMETERS`. Experiments run on an FMU are checked
#: against the FMU's own modelDescription (tvharness.variables): the harness keeps no copy
#: of the FMU's parameter table.
REFERENCE_OPTIONS = {"traction_law": ("Integer", 0, 0, 1), "solver": ("Integer", 1, 0, 1),
                     "coupling": ("Boolean", True, None, None)}

#: metrics that thresholds may name (see metrics.py)
GATEABLE = (
    "rmse_Y", "rmse_X", "rmse_pos", "rmse_psi", "rmse_psi_unwrapped", "final_error", "max_lateral",
    "cross_track_rms", "cross_track_max", "rmse_yaw_rate", "rmse_ax", "rmse_ay",
)

#: free-text keys allowed in every section
FREE_TEXT = ("description", "note", "comment")
#: the keys each section may have (provenance is free-form: kind, recorded_by, licence required)
KEYS = {
    "": ("format", "name", "manoeuvre", "description", "vehicle", "provenance", "files", "inputs", "pose",
         "imu", "currents", "truth", "trajectory", "reconstruction", "acceptance", "paper_reference"),
    "vehicle": ("name", "parameters"),
    "file": ("path", "units", "time_offset", "time_map", "slow_sampling"),
    "inputs": ("file", "time", "left", "right", "source", "interpolation"),
    "pose": ("file", "time", "X", "Y", "psi"),
    "truth": ("file", "time", "X", "Y", "psi"),
    "imu": ("file", "time", "ax", "ay", "az", "gz", "gravity"),
    "currents": ("file", "time", "left", "right", "sense"),
    "reconstruction": ("method", "stationary", "lowpass_hz", "end_at_rest", "gyro_bias", "at_rest"),
    "acceptance": ("gate", "thresholds", "rationale", "basis"),
    "paper_reference": GATEABLE + ("source",),
}
UNKNOWN_KEYS = ("error", "warn")

# a decimal number as written in a CSV file: no underscores (float() takes "4_0"), no
# hex, no non-ASCII digits (float() takes "４"), no "nan"/"inf" (reported separately)
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)\Z", re.IGNORECASE)

#: a log whose median time step is at least this long (s) over at least MS_AS_S_ROWS rows
#: is refused (milliseconds declared as seconds?) unless ``files.<id>.slow_sampling = true``
#: says it really is sampled that slowly: vehicle logs are sampled faster
MS_AS_S_STEP = 1.0
MS_AS_S_ROWS = 20
#: the fewest samples of an IMU log: the reconstruction's 5-sample moving averages and a
#: 2nd-order zero-phase low-pass (which pads 9 samples on each side) need them
MIN_IMU_SAMPLES = 10
MIN_LOWPASS_SAMPLES = MIN_IMU_SAMPLES
#: a measurement log that goes on this long past the last input row gets a warning
PAST_INPUTS_S = 1.0
#: the largest gyro bias that can be declared (rad/s): 2000 deg/s, the widest MEMS gyro range
MAX_GYRO_BIAS = 35.0
#: commanded motion inside a window that looks "at rest", longer than this, is a warning
MOVING_AT_REST_S = 0.25


def file_stem(name: str) -> str:
    """``name`` as a file name: letters, digits, '.', '_', '-' only, no leading dot."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return s[:80] or "experiment"


# --------------------------------------------------------------------------- reading files
def _read_bytes(path: Path, reported: Path | None = None, what: str = "file") -> bytes:
    """The bytes of ``path``; an ExperimentError naming ``reported`` (default: path) otherwise."""
    return textio.read_bytes(path, what, reported)


def _decode(path: Path, raw: bytes) -> str:
    """UTF-8 text (a BOM is allowed); an undecodable byte is an error at its line:column."""
    return textio.decode(path, raw)


# --------------------------------------------------------------------------- CSV
@dataclass
class Table:
    """One CSV file, every declared column converted to SI."""

    path: Path
    header: list[str]
    data: dict[str, np.ndarray]
    units: dict[str, str]

    def __len__(self) -> int:
        return len(next(iter(self.data.values())))


def read_csv(path: Path, units: dict[str, str], time_column: str | None = None,
             meta_path: Path | None = None) -> Table:
    """Read a numeric CSV file with a header line.

    ``units`` maps every column of the header to its unit.  Values are converted
    to SI.  ``time_column`` (if given) must be strictly increasing.  Cells are plain
    decimal numbers (``4_0``, ``0x10`` or ``４`` are refused).
    """
    path = Path(path)
    if not path.is_file():
        raise ExperimentError(meta_path or path, 1, 0, f"data file not found: {path}")
    text = _decode(path, _read_bytes(path, meta_path, "data file"))
    numbered = textio.csv_rows(path, text)
    lines = [ln for ln, _ in numbered]
    rows = [r for _, r in numbered]
    if not rows or not any(c.strip() for c in rows[0]):
        raise ExperimentError(path, 1, 1, "empty file (no header line)")
    header = [c.strip() for c in rows[0]]
    if len(rows) < 2:
        raise ExperimentError(path, 2, 1, "empty file (header but no data rows)")
    for j, name in enumerate(header):
        if name in header[:j]:
            raise ExperimentError(path, 1, j + 1, "duplicate column name", name)
        if name not in units:
            raise ExperimentError(path, 1, j + 1, "no unit declared in the metadata for this column",
                                  name)
        u = units[name]
        if lookup(u) is None:
            raise ExperimentError(path, 1, j + 1, f"unknown unit '{u}' (known: {', '.join(sorted(UNITS))})",
                                  name)
    for name in units:
        if name not in header:
            raise ExperimentError(path, 1, 0, f"missing column '{name}' (declared in the metadata; "
                                              f"header has: {', '.join(header)})")
    n = len(rows) - 1
    cols = np.empty((len(header), n))
    for i, row in enumerate(rows[1:]):
        line = lines[i + 1]
        if len(row) != len(header):
            raise ExperimentError(path, line, min(len(row), len(header)) + 1,
                                  f"row has {len(row)} fields, header has {len(header)}")
        for j, cell in enumerate(row):
            s = cell.strip()
            if _NUMBER.match(s):
                v = float(s)
                if not math.isfinite(v):
                    raise ExperimentError(path, line, j + 1, f"NaN or infinite value '{s}' (out of range)",
                                          header[j])
            elif _NON_FINITE.match(s):
                raise ExperimentError(path, line, j + 1, f"NaN or infinite value '{s}'", header[j])
            else:
                what = "empty value" if not s else f"not a number: '{s}'"
                raise ExperimentError(path, line, j + 1, what, header[j]) from None
            cols[j, i] = v
    data = {}
    for j, name in enumerate(header):
        data[name] = cols[j] * lookup(units[name])[1]
    if time_column is not None:
        t = data[time_column]
        j = header.index(time_column)
        d = np.diff(t)
        bad = np.nonzero(d <= 0)[0]
        if bad.size:
            k = int(bad[0])
            kind = "duplicate time" if d[k] == 0 else "non-monotonic time"
            raise ExperimentError(path, lines[k + 2], j + 1,
                                  f"{kind}: {rows[k + 2][j].strip()} after {rows[k + 1][j].strip()} "
                                  f"on line {lines[k + 1]}", time_column)
    return Table(path, header, data, dict(units))


# --------------------------------------------------------------------------- metadata
@dataclass
class Signals:
    """Columns of one stream, in SI, on their own time base."""

    file: Path
    t: np.ndarray
    values: dict[str, np.ndarray]


@dataclass
class Reconstruction:
    method: str = "gyro"            # "gyro" (yaw from gyro, rotate, integrate) or "paper"
    stationary: Any = "auto"        # "auto" or [t_start, t_end] (s) at the start of the run
    lowpass_hz: float | None = None
    end_at_rest: Any = "auto"       # "auto", true, false, or [t_start, t_end] of the final rest
    gyro_bias: Any = "stationary"   # "stationary" (mean over the window), "none", or a number (rad/s)
    at_rest: bool = True            # false: the window is a bias window of a vehicle in steady motion


@dataclass
class Experiment:
    meta_path: Path
    name: str
    manoeuvre: str
    description: str
    vehicle: dict
    parameters: dict
    provenance: dict
    inputs: Signals                 # values: omega_L, omega_R in rad/s
    input_source: str
    interpolation: str
    pose: Signals | None = None     # values: X, Y[, psi]
    imu: Signals | None = None      # values: ax, ay[, az][, gz]
    currents: Signals | None = None  # values: left, right motor currents in A (optional)
    #: what the current log measures of the motors' armature currents (:mod:`tvharness.currents`)
    current_sense: str = "signed"
    truth: Signals | None = None    # optional true pose (synthetic runs): X, Y[, psi]
    gravity_included: bool = True
    trajectory: str = "pose"        # "pose" | "imu" | "none"
    reconstruction: Reconstruction = field(default_factory=Reconstruction)
    gate: bool = True
    thresholds: dict = field(default_factory=dict)
    acceptance: dict = field(default_factory=dict)
    paper_reference: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)   # "file:line:column: text"
    #: every parameter's value for this run: the model's start values + the overrides
    #: (only the overrides until :func:`check_parameters` ran with the FMU or the reference model)
    start_values: dict = field(default_factory=dict)
    #: which input sides are track surface speeds (m/s, divided by r), and their raw values
    surface_speed: dict = field(default_factory=dict)
    checked_against: str | None = None
    parameter_units: dict = field(default_factory=dict)   # as declared (after check_parameters)
    #: ``{file id: seconds}`` added to each file's time column (``files.<id>.time_offset``)
    time_offsets: dict = field(default_factory=dict)
    #: ``{file id: [[t, offset], ...]}``: the drifting clocks (``files.<id>.time_map``, a
    #: piecewise-linear offset of the file's own time, added after ``time_offset``)
    time_maps: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.inputs.t[-1])

    @property
    def file_stem(self) -> str:
        """The name as used in the report's file names (sanitised)."""
        return file_stem(self.name)

    def measurement_times(self) -> np.ndarray:
        """The times at which the model is sampled and compared."""
        src = {"pose": self.pose, "imu": self.imu}.get(self.trajectory)
        if src is None:
            src = self.imu or self.pose or self.inputs
        return src.t


def key_position(text: str, key: str, after: str | None = None) -> tuple[int, int]:
    """(line, column) of ``key`` as a JSON/TOML key (after the key ``after`` if given)."""
    start = 0
    if after:
        m = re.search(r'["\']?\b' + re.escape(after) + r'\b["\']?\s*[:=\]]', text)
        if m is None:
            m = re.search(r"\[\s*" + re.escape(after) + r"\b", text)
        start = m.end() if m else 0
    m = re.compile(r'["\']?\b' + re.escape(key) + r'\b["\']?\s*[:=]').search(text, start)
    if m is None and start:
        m = re.compile(r'["\']?\b' + re.escape(key) + r'\b["\']?\s*[:=]').search(text)
    if m is None:
        return 1, 0
    line = text.count("\n", 0, m.start()) + 1
    return line, m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1


def _line_of(text: str, key: str) -> int:
    return key_position(text, key)[0]


class _Meta:
    """Metadata access that reports missing or bad keys with a line and column."""

    def __init__(self, path: Path, text: str, data: dict, unknown_keys: str = "error"):
        self.path, self.text, self.data = path, text, data
        self.unknown_keys = unknown_keys
        self.warnings: list[str] = []

    def err(self, key: str, msg: str, section: str | None = None) -> ExperimentError:
        line, col = key_position(self.text, key, section)
        return ExperimentError(self.path, line, col, msg)

    def warn(self, key: str, msg: str, section: str | None = None):
        line, col = key_position(self.text, key, section)
        self.warnings.append(f"{self.path}:{line}:{col}: warning: {msg}")

    def get(self, d: dict, key: str, kind=None, default=..., where: str = ""):
        if key not in d:
            if default is ...:
                raise self.err(where or key, f"missing key '{key}'" + (f" in '{where}'" if where else ""))
            return default
        v = d[key]
        if kind is not None and (not isinstance(v, kind) or (isinstance(v, bool) and bool not in _kinds(kind))):
            raise self.err(key, f"key '{key}'{_in(where)} must be {_kind_name(kind)}, "
                                f"got {_describe(v)}", where or None)
        return v

    def known_keys(self, d: dict, section: str, where: str = ""):
        """Every key of ``d`` is one the section may have; else an error (or a warning)."""
        allowed = KEYS[section] + FREE_TEXT
        for k in d:
            if k in allowed:
                continue
            close = difflib.get_close_matches(str(k), allowed, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            msg = (f"unknown key '{k}' {('in ' + repr(where)) if where else 'at the top level'} "
                   f"(known: {', '.join(allowed)}){hint}")
            if self.unknown_keys == "warn":
                self.warn(str(k), msg + " -- ignored", where or None)
            else:
                raise self.err(str(k), msg + " (--unknown-keys warn to ignore it)", where or None)


def _kinds(kind) -> tuple:
    return kind if isinstance(kind, tuple) else (kind,)


def _kind_name(kind) -> str:
    names = {str: "a string", dict: "a table/object", bool: "true or false", list: "a list",
             int: "a number", float: "a number"}
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in _kinds(kind)))


def _describe(v) -> str:
    kind = {bool: "true/false", str: "a string", dict: "a table/object", list: "a list",
            type(None): "null"}.get(type(v), type(v).__name__)
    text = repr(v)
    return f"{kind} {text[:40]}" if kind not in ("a table/object", "a list") else kind


def _in(where: str) -> str:
    return f" in '{where}'" if where else ""


def read_metadata(path: Path) -> tuple[dict, str]:
    """``(data, text)`` of a metadata file (JSON or TOML by its suffix; see
    :func:`tvharness.textio.parse_document`: duplicate keys, nesting, an object at the top)."""
    path = Path(path)
    text = _decode(path, _read_bytes(path, what="metadata file"))
    kind = "toml" if path.suffix.lower() == ".toml" else "json"
    return textio.parse_document(path, text, kind, "metadata"), text


def is_experiment_file(path: Path) -> bool:
    """A .json/.toml file whose text names the format tvharness-experiment/*."""
    path = Path(path)
    if path.suffix.lower() not in METADATA_SUFFIXES:
        return False
    try:
        return b"tvharness-experiment/" in path.read_bytes()
    except OSError:
        return False


def _why_skipped(q: Path) -> str | None:
    """Why a .json/.toml file in a folder is not an experiment (None: it is one)."""
    try:
        raw = q.read_bytes()
    except OSError as e:
        return {errno.ELOOP: "a symbolic link loop", errno.ENOENT: "a broken symbolic link",
                errno.EISDIR: "a folder"}.get(e.errno, f"cannot be read ({e.strerror})")
    if b"tvharness-experiment/" in raw:
        return None
    if not raw.strip():
        return "an empty file"
    try:
        data = textio.parse_document(q, textio.decode(q, raw))
    except ExperimentError:
        return "not a tvharness-experiment file (and not valid JSON/TOML either)"
    fmt = data.get("format")
    if fmt is not None:
        return f"its 'format' is {fmt!r}, not '{FORMAT}'"
    return f"not a tvharness-experiment file (no \"format\": \"{FORMAT}\")"


def discover(paths, skipped: list | None = None) -> list[Path]:
    """Metadata files given directly or found (non-recursively, sorted) in folders.

    A ``.json``/``.toml`` file in a folder that is not an experiment (empty, another
    format, a misspelled format, a broken link) is not silently passed over: it is
    appended to ``skipped`` as ``(path, reason)``.
    """
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        try:
            p.stat()
        except OSError as e:
            why = {errno.ELOOP: "a symbolic link loop",
                   errno.ENOENT: "a broken symbolic link" if p.is_symlink() else "no such file or folder"}
            raise ExperimentError(p, 0, 0, why.get(e.errno, e.strerror or str(e))) from None
        if p.is_dir():
            try:
                entries = sorted(p.iterdir())
            except OSError as e:
                raise ExperimentError(p, 0, 0, f"cannot list the folder: {e.strerror}") from None
            for q in entries:
                if q.suffix.lower() not in METADATA_SUFFIXES:
                    continue
                why = _why_skipped(q)
                if why is None:
                    out.append(q)
                elif skipped is not None:
                    skipped.append((q, why))
        elif p.is_file():
            out.append(p)
        else:
            raise ExperimentError(p, 0, 0, "not a file or folder")
    return out


def _signed(name: str) -> tuple[str, float]:
    name = name.strip()
    if name.startswith("-"):
        return name[1:].strip(), -1.0
    return name.lstrip("+").strip(), 1.0


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# --------------------------------------------------------------------------- parameters
def parameter_table(fmu=None) -> dict:
    """``{name: tvharness.variables.Variable}``: the FMU's parameters as its
    modelDescription declares them, or (``fmu=None``) those of the reference model."""
    if fmu is not None:
        return parameters(fmu)
    table = {}
    for n, v in PAPER_PARAMETERS.items():
        table[n] = Variable(n, -1, "Real", "parameter", "fixed", v, None, None, None, "reference model")
    for n, (kind, start, lo, hi) in REFERENCE_OPTIONS.items():
        table[n] = Variable(n, -1, kind, "parameter", "fixed", start, lo, hi, None, "reference model")
    return table


def check_parameters(exp: Experiment, fmu=None, table: dict | None = None) -> Experiment:
    """Check ``exp``'s vehicle parameters against the FMU's declaration (name, type,
    declared min/max; ``fmu=None``: the reference model's table, where an unknown name
    is a warning, since that model ignores it) and coerce them to the FMU's types.
    Sets ``exp.start_values`` from the FMU's start values, and re-converts track
    surface speeds when the sprocket radius differs.  Raises ExperimentError at the
    parameter's line in the metadata."""
    table = parameter_table(fmu) if table is None else table
    text = metadata_text(exp)
    checked = {}
    for k, v in exp.parameters.items():
        line, col = key_position(text, k, "parameters")
        if k not in table:
            close = difflib.get_close_matches(k, list(table), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            if fmu is None:
                exp.warnings.append(f"{exp.meta_path}:{line}:{col}: warning: vehicle parameter '{k}' is not "
                                    f"a parameter of the reference model; ignored{hint}")
                continue
            raise ExperimentError(exp.meta_path, line, col,
                                  f"the FMU has no parameter '{k}'{hint} (it has: {', '.join(table)})")
        try:
            checked[k] = table[k].coerce(v)
        except ValueError as e:
            src = f"the FMU's modelDescription ({Path(fmu).name})" if fmu is not None else "the reference model"
            raise ExperimentError(exp.meta_path, line, col, f"vehicle parameter {e} (as declared by {src})") \
                from None
    exp.parameters = checked
    exp.parameter_units = {k: table[k].unit for k in checked if table[k].unit}
    exp.start_values = {**{n: var.start for n, var in table.items()}, **checked}
    exp.checked_against = str(fmu) if fmu is not None else "reference model"
    r = exp.start_values.get("r")
    for key, raw in exp.surface_speed.items():
        if not _number(r) or r <= 0:
            raise ExperimentError(exp.meta_path, *key_position(text, "r", "parameters"),
                                  f"the inputs are track surface speeds, which need the sprocket radius r > 0, "
                                  f"got {r!r}")
        exp.inputs.values[key] = raw / r
    return exp


def input_files(paths, experiments, fmu=None, extra=()) -> list:
    """Everything a run reads: the given paths, every metadata and data file, the FMU."""
    out = list(paths) + list(extra) + ([fmu] if fmu else [])
    for e in experiments:
        out.append(e.meta_path)
        out += [s.file for s in (e.inputs, e.pose, e.imu, e.currents, e.truth) if s is not None]
    return out


def metadata_text(exp: Experiment) -> str:
    """The experiment's metadata file as text ("" when it cannot be read again)."""
    try:
        return Path(exp.meta_path).read_bytes().decode("utf-8-sig", "replace")
    except OSError:
        return ""


# --------------------------------------------------------------------------- the loader
def load_experiment(path, fmu=None, unknown_keys: str = "error") -> Experiment:
    """Load and check one experiment (metadata + CSV files).

    With ``fmu`` the vehicle parameters are also checked against the FMU's
    declaration (:func:`check_parameters`); without, only their types.
    ``unknown_keys="warn"`` turns an unknown metadata key into a warning.
    """
    if unknown_keys not in UNKNOWN_KEYS:
        raise ValueError(f"unknown_keys must be one of {UNKNOWN_KEYS}")
    path = Path(path)
    data, text = read_metadata(path)
    L = _Loader(path, _Meta(path, text, data, unknown_keys))
    head = L.header()
    r = L.sprocket_radius(head["parameters"])
    inputs, input_source, interpolation, surface = L.inputs(r)
    pose, truth = L.pose_like("pose"), L.pose_like("truth")
    imu, gravity_included = L.imu()
    currents = L.currents(inputs)
    trajectory = L.trajectory(pose, imu, inputs)
    recon = _reconstruction(L.M, data, imu, trajectory)
    acc, gate, thresholds, paper_reference = L.acceptance()
    exp = Experiment(
        meta_path=path, inputs=inputs, input_source=input_source, interpolation=interpolation, pose=pose, imu=imu,
        currents=currents, truth=truth, gravity_included=gravity_included, trajectory=trajectory,
        reconstruction=recon, gate=gate, thresholds=dict(thresholds), acceptance=acc,
        paper_reference=paper_reference, meta=data, warnings=L.M.warnings, start_values=dict(head["parameters"]),
        surface_speed=surface, time_offsets=L.time_offsets, time_maps=L.time_maps,
        current_sense=L.current_sense, **head)
    if fmu is not None or (surface and r is None):
        check_parameters(exp, fmu)
    return exp


class _Loader:
    """The sections of one experiment's metadata, read and checked (see :func:`load_experiment`);
    the CSV files are read once each (:meth:`table`)."""

    def __init__(self, path: Path, M: "_Meta"):
        self.path, self.M, self.data = path, M, M.data
        self.files_meta: dict = {}
        self.tables: dict[str, Table] = {}
        self.time_cols: dict[str, str] = {}
        self.time_offsets: dict[str, float] = {}
        self.time_maps: dict[str, list] = {}
        self.current_sense = "signed"

    def header(self) -> dict:
        """format, name, manoeuvre, description, vehicle and its parameters, provenance, files."""
        M, data = self.M, self.data
        fmt = M.get(data, "format", str)
        if fmt != FORMAT:
            raise M.err("format", f"unsupported format '{fmt}' (this harness reads '{FORMAT}')")
        M.known_keys(data, "")
        name = M.get(data, "name", str)
        if not name.strip():
            raise M.err("name", "'name' is empty")
        if re.search(r"[\x00-\x1f\x7f]", name):
            raise M.err("name", f"'name' contains a control character: {name!r}")
        manoeuvre = M.get(data, "manoeuvre", str)
        description = M.get(data, "description", str, "")
        vehicle = M.get(data, "vehicle", dict)
        M.known_keys(vehicle, "vehicle", "vehicle")
        params = dict(M.get(vehicle, "parameters", dict, {}, where="vehicle"))
        for k, v in params.items():
            if isinstance(v, bool) or isinstance(v, int):
                continue
            if isinstance(v, float):
                if not math.isfinite(v):
                    raise M.err(k, f"vehicle parameter '{k}' = {v!r} is not a finite number", "parameters")
                continue
            raise M.err(k, f"vehicle parameter '{k}' must be a number or true/false, got {_describe(v)}",
                        "parameters")
        provenance = M.get(data, "provenance", dict)
        kind = M.get(provenance, "kind", str, where="provenance")
        if kind not in ("real", "synthetic"):
            raise M.err("kind", f"provenance kind must be 'real' or 'synthetic', got '{kind}'")
        for k in ("recorded_by", "licence"):
            M.get(provenance, k, str, where="provenance")
        self.files_meta = M.get(data, "files", dict)
        return {"name": name, "manoeuvre": manoeuvre, "description": description, "vehicle": vehicle,
                "parameters": params, "provenance": provenance}

    def stream_spec(self, section: str, required: tuple[str, ...], optional: tuple[str, ...]):
        """``(spec, file id, time column, {role: (column, sign)})`` of a stream section."""
        M = self.M
        spec = M.get(self.data, section, dict)
        M.known_keys(spec, section, section)
        fid = M.get(spec, "file", str, where=section)
        if fid not in self.files_meta:
            raise M.err("file", f"'{section}.file' names '{fid}', which is not in 'files'", section)
        tcol = M.get(spec, "time", str, where=section)
        cols = {}
        for role in required + optional:
            if role in spec:
                cols[role] = _signed(M.get(spec, role, str, where=section))
            elif role in required:
                raise M.err(section, f"missing key '{role}' in '{section}'")
        return spec, fid, tcol, cols

    def table(self, fid: str, tcol: str) -> Table:
        """The CSV file ``fid`` (read once), its time column ``tcol`` offset and checked."""
        M = self.M
        if fid in self.tables:
            if self.time_cols[fid] != tcol:
                raise M.err("time", f"file '{fid}' used with two different time columns")
            return self.tables[fid]
        fm = M.get(self.files_meta, fid, dict, where="files")
        M.known_keys(fm, "file", fid)
        rel = M.get(fm, "path", str, where=fid)
        units = M.get(fm, "units", dict, where=fid)
        for col, unit in units.items():
            if not isinstance(unit, str):
                raise M.err(fid, f"unit of column '{col}' must be a string, got {type(unit).__name__}")
        if not rel.strip():
            raise M.err("path", f"the path of file '{fid}' is empty", fid)
        offset = M.get(fm, "time_offset", None, 0.0, where=fid)
        if not _number(offset):
            raise M.err("time_offset", f"files.{fid}.time_offset must be a finite number of seconds, "
                                       f"got {_describe(offset)}", fid)
        fpath = self.data_file(fid, rel)
        head = _decode(fpath, _read_bytes(fpath, self.path, "data file")).split("\n", 1)[0]
        header = [c.strip() for c in head.strip().split(",")]
        if tcol not in header and header != [""]:
            raise ExperimentError(fpath, 1, 0, f"missing column '{tcol}' (the time column; "
                                               f"header has: {', '.join(header)})")
        tab = self.tables[fid] = read_csv(fpath, units, tcol if tcol in header else None, meta_path=self.path)
        self.time_cols[fid] = tcol
        if offset and tcol in tab.header:
            t = tab.data[tcol]
            span = float(t[-1] - t[0])
            if abs(offset) >= span:
                raise M.err("time_offset", f"files.{fid}.time_offset = {offset:g} s is as long as the log itself "
                                           f"({span:g} s, {fpath.name}): a time offset aligns two logs of one run "
                                           "and must be shorter than the run (a unit mistake? ms for s?)", fid)
            tab.data[tcol] = t + float(offset)
        self.time_offsets[fid] = float(offset)
        if "time_map" in fm and tcol in tab.header:
            self.apply_time_map(fid, fm["time_map"], tab, tcol, fpath)
        if tcol in tab.header:
            _check_time_step(M, fid, fm, tab, tcol)
        return tab

    def apply_time_map(self, fid: str, knots, tab: Table, tcol: str, fpath: Path) -> None:
        """``files.<id>.time_map``: checked (:func:`tvharness.timing.check_time_map`) and
        added to the file's times (its own clock, before ``time_offset``)."""
        M = self.M
        t = tab.data[tcol] - self.time_offsets.get(fid, 0.0)
        why = check_time_map(knots, float(t[-1] - t[0]))
        if why:
            raise M.err("time_map", f"files.{fid}.time_map ({fpath.name}): {why}", fid)
        tab.data[tcol] = tab.data[tcol] + TimeMap([tuple(k) for k in knots]).offset(t)
        self.time_maps[fid] = [[float(a), float(b)] for a, b in knots]

    def data_file(self, fid: str, rel: str) -> Path:
        """The resolved path of data file ``rel``; an error at ``fid`` when it is not a file."""
        M, base = self.M, self.path.parent
        try:
            fpath = (base / rel).resolve() if not os.path.isabs(rel) else Path(rel)
        except (OSError, RuntimeError) as e:  # RuntimeError: a symlink loop (Python < 3.13)
            why = "is a symbolic link loop" if "loop" in str(e).lower() else f"cannot be resolved: {e}"
            raise M.err(fid, f"data file '{rel}' {why}") from None
        except ValueError as e:  # e.g. an embedded NUL
            raise M.err(fid, f"data file path {rel!r} is not a valid path: {e}") from None
        try:
            is_file = fpath.is_file()
        except (OSError, ValueError):
            is_file = False
        if not is_file:
            why = _why_missing(base / rel)
            raise M.err(fid, f"data file '{rel}' {why} (resolved to {fpath})")
        return fpath

    @staticmethod
    def check_role(tab: Table, col: str, role: str):
        if col not in tab.header:
            raise ExperimentError(tab.path, 1, 0, f"missing column '{col}' (header has: "
                                                  f"{', '.join(tab.header)})")
        dim = UNITS[tab.units[col]][0]
        if dim not in ROLE_DIMENSIONS[role]:
            raise ExperimentError(tab.path, 1, tab.header.index(col) + 1,
                                  f"unit '{tab.units[col]}' is a {dim}, but this column is used as "
                                  f"{role.replace('_', ' ')} (needs {' or '.join(ROLE_DIMENSIONS[role])})", col)

    @staticmethod
    def sprocket_radius(params: dict):
        """The sprocket radius for track surface speeds: the experiment's own, else (until
        check_parameters converts them again with the FMU's start value) the reference
        model's, which is the FMU's start value (test_harness_fmu.py checks that); None
        when it is not a number > 0 (reported by check_parameters if the inputs need it)."""
        r = params["r"] if "r" in params else PAPER_PARAMETERS["r"]
        return r if _number(r) and r > 0 else None

    def inputs(self, r):
        """``(Signals of omega_L, omega_R, source, interpolation, {side: surface speed})``."""
        M = self.M
        spec, fid, tcol, cols = self.stream_spec("inputs", ("left", "right"), ())
        tab = self.table(fid, tcol)
        self.check_role(tab, tcol, "time")
        vals, surface = {}, {}
        for role, key in (("left", "omega_L"), ("right", "omega_R")):
            col, sign = cols[role]
            self.check_role(tab, col, "track_speed")
            v = sign * tab.data[col]
            if UNITS[tab.units[col]][0] == "velocity":
                surface[key] = v
                v = v / r if r else v * np.nan  # surface speed -> sprocket speed
            vals[key] = v
        t_in = tab.data[tcol]
        input_source = M.get(spec, "source", str, "commanded", where="inputs")
        if input_source not in ("commanded", "measured"):
            raise M.err("source", f"inputs.source must be 'commanded' or 'measured', got '{input_source}'")
        interpolation = M.get(spec, "interpolation", str, "previous", where="inputs")
        if interpolation not in ("previous", "linear"):
            raise M.err("interpolation", f"inputs.interpolation must be 'previous' or 'linear', got '{interpolation}'")
        if t_in[-1] - t_in[0] > 3600:
            M.warnings.append(f"{tab.path}:2:{tab.header.index(tcol) + 1}: warning: the inputs span "
                              f"{t_in[-1] - t_in[0]:g} s: the model will simulate all of it "
                              f"(time unit '{tab.units[tcol]}': right?)")
        return Signals(tab.path, t_in, vals), input_source, interpolation, surface

    def signals(self, section: str, required, optional, role_of) -> tuple:
        """``(Signals, spec)`` of a stream section; ``role_of(role)`` is each column's role."""
        spec, fid, tcol, cols = self.stream_spec(section, required, optional)
        tab = self.table(fid, tcol)
        self.check_role(tab, tcol, "time")
        vals = {}
        for role, (col, sign) in cols.items():
            self.check_role(tab, col, role_of(role))
            vals[role] = sign * tab.data[col]
        return Signals(tab.path, tab.data[tcol], vals), spec

    def pose_like(self, section: str) -> Signals | None:
        if section not in self.data:
            return None
        return self.signals(section, ("X", "Y"), ("psi",), lambda r: "heading" if r == "psi" else "position")[0]

    def imu(self):
        """``(Signals or None, gravity included?)``."""
        if "imu" not in self.data:
            return None, True
        imu, spec = self.signals("imu", ("ax", "ay"), ("az", "gz"), lambda r: "gyro" if r == "gz" else "acceleration")
        if len(imu.t) < MIN_IMU_SAMPLES:
            raise ExperimentError(imu.file, len(imu.t) + 1, 1, f"the IMU log has {len(imu.t)} sample(s); an IMU log needs "
                                                              f"at least {MIN_IMU_SAMPLES} (the reconstruction's moving "
                                                              "averages and filters)")
        g = self.M.get(spec, "gravity", str, "included", where="imu")
        if g not in ("included", "removed"):
            raise self.M.err("gravity", f"imu.gravity must be 'included' or 'removed', got '{g}'")
        return imu, g == "included"

    def currents(self, inputs: Signals) -> Signals | None:
        if "currents" not in self.data:
            return None
        currents, spec = self.signals("currents", ("left", "right"), (), lambda r: "current")
        _check_overlap(self.M, "currents", currents, inputs)
        sense = self.M.get(spec, "sense", str, "signed", where="currents")
        if sense not in SENSES:
            raise self.M.err("sense", f"currents.sense must be one of {', '.join(SENSES)}, got {sense!r}")
        self.current_sense = sense
        return currents

    def trajectory(self, pose, imu, inputs) -> str:
        """The ``trajectory`` key, checked against the streams, and their overlap with the inputs."""
        M = self.M
        if pose is None and imu is None:
            raise M.err("name", "the experiment has no measurement: give 'pose' and/or 'imu'")
        trajectory = M.get(self.data, "trajectory", str, "pose" if pose is not None else "imu")
        if trajectory not in ("pose", "imu", "none"):
            raise M.err("trajectory", f"'trajectory' must be pose, imu or none, got '{trajectory}'")
        if trajectory == "pose" and pose is None:
            raise M.err("trajectory", "'trajectory' is 'pose' but there is no 'pose' section")
        if trajectory == "imu" and imu is None:
            raise M.err("trajectory", "'trajectory' is 'imu' but there is no 'imu' section")
        # the measurements must overlap the inputs: the model starts at the first input time
        for section, sig in (("pose", pose if trajectory == "pose" else None), ("imu", imu)):
            if sig is not None:
                _check_overlap(M, section, sig, inputs)
        return trajectory

    def acceptance(self):
        """``(acceptance section, gate, thresholds, paper_reference)``, every value checked."""
        M = self.M
        acc = M.get(self.data, "acceptance", dict)
        M.known_keys(acc, "acceptance", "acceptance")
        gate = M.get(acc, "gate", bool, where="acceptance")
        thresholds = M.get(acc, "thresholds", dict, {}, where="acceptance")
        for k, v in thresholds.items():
            if k not in GATEABLE:
                raise M.err(k, f"unknown metric '{k}' in thresholds (known: {', '.join(GATEABLE)})", "thresholds")
            if isinstance(v, float) and math.isnan(v):
                raise M.err(k, f"threshold '{k}' is NaN, which no value can exceed: the gate could never "
                               "fail; give a finite non-negative number", "thresholds")
            if not _number(v) or v < 0:
                raise M.err(k, f"threshold '{k}' must be a finite non-negative number, got {_describe(v)}",
                            "thresholds")
        paper_reference = M.get(self.data, "paper_reference", dict, {})
        M.known_keys(paper_reference, "paper_reference", "paper_reference")
        for k, v in paper_reference.items():
            if k in GATEABLE and not _number(v):
                raise M.err(k, f"paper_reference '{k}' must be a finite number, got {_describe(v)}",
                            "paper_reference")
        return acc, gate, thresholds, paper_reference


def _why_missing(p: Path) -> str:
    try:
        os.stat(p)
    except OSError as e:
        if e.errno == errno.ELOOP:
            return "is a symbolic link loop"
        if e.errno == errno.ENOENT and os.path.islink(p):
            return "is a broken symbolic link"
        return "not found"
    except ValueError:
        return "is not a valid path"
    return "is not a file"


def _check_time_step(M: _Meta, fid: str, fm: dict, tab: Table, tcol: str):
    """A log whose time steps are implausibly long for a vehicle (probably milliseconds
    declared as seconds: a 20-s log would simulate 20 000 s) is refused, unless the file
    says ``slow_sampling = true`` (then it is a warning)."""
    slow = M.get(fm, "slow_sampling", bool, False, where=fid)
    t = tab.data[tcol]
    if len(t) < MS_AS_S_ROWS:
        return
    dt = float(np.median(np.diff(t)))
    if dt < MS_AS_S_STEP:
        return
    unit = tab.units[tcol]
    smaller = {"s": "ms", "ms": "us"}.get(unit.strip())
    hint = (f"if the stamps are {'milliseconds' if smaller == 'ms' else 'microseconds'}, declare the unit "
            f"'{smaller}'; " if smaller else "")
    what = (f"time column '{tcol}' (unit '{unit}') steps by {dt:g} s (median) over {len(t)} rows, "
            f"{t[-1] - t[0]:g} s in all: slow for a vehicle log")
    col = tab.header.index(tcol) + 1
    if slow:
        M.warnings.append(f"{tab.path}:2:{col}: warning: {what} (files.{fid}.slow_sampling = true)")
        return
    raise ExperimentError(tab.path, 2, col, f"{what}; {hint}if the log really is sampled this slowly, say so "
                                            f"in the metadata: files.{fid}.slow_sampling = true")


def _check_overlap(M: _Meta, section: str, sig: Signals, inputs: Signals):
    """At least 2 measured samples inside the inputs' time span (after the first input
    row, for a one-row input); samples before it, or long after it, are warnings."""
    t, t0, t1 = sig.t, float(inputs.t[0]), float(inputs.t[-1])
    end = t1 if len(inputs.t) > 1 else math.inf
    inside = int(np.count_nonzero((t >= t0) & (t <= end)))
    span = f"{t[0]:g} to {t[-1]:g} s"
    ispan = f"{inputs.file.name}: {t0:g} to {t1:g} s"
    if inside < 2:
        raise ExperimentError(sig.file, 2, 1, f"the {section} log ({span}) does not overlap the inputs "
                                              f"({ispan}): the model runs from the first input time, and "
                                              f"{inside} measured sample(s) fall inside the inputs' span, "
                                              "at least 2 are needed (a common time origin? the same time "
                                              "unit?)")
    before = int(np.count_nonzero(t < t0))
    if before:
        M.warnings.append(f"{sig.file}:2:1: warning: {before} of the {len(t)} {section} samples ({t[0]:g} to "
                          f"{t[before - 1]:g} s) come before the first input time ({ispan}) and are not compared")
    past = float(t[-1]) - t1
    if len(inputs.t) > 1 and past > max(PAST_INPUTS_S, 0.05 * (t1 - t0)):
        M.warnings.append(f"{sig.file}:{len(t) + 1}:1: warning: the {section} log goes on {past:g} s past the "
                          f"last input row ({ispan}); the inputs are held at their last value there")


def _reconstruction(M: _Meta, data: dict, imu: Signals | None, trajectory: str) -> Reconstruction:
    """The ``reconstruction`` section, every value checked (types, ranges, windows
    inside the IMU log, the low-pass below the IMU's Nyquist frequency)."""
    S = "reconstruction"
    rc = M.get(data, S, dict, {})
    if rc and imu is None:
        raise M.err(S, "'reconstruction' is given but there is no 'imu' section for it to act on")
    M.known_keys(rc, S, S)
    method = M.get(rc, "method", str, "gyro", where=S)
    if method not in ("gyro", "paper"):
        raise M.err("method", f"reconstruction.method must be 'gyro' or 'paper', got '{method}'", S)
    if method == "gyro" and trajectory == "imu" and "gz" not in imu.values:
        raise M.err("method", "reconstruction.method 'gyro' needs an imu 'gz' column", S)
    if imu is None:
        return Reconstruction(method=method)
    t = imu.t
    ispan = f"the IMU log runs {t[0]:g} to {t[-1]:g} s"

    def window(key, v):
        if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
            raise M.err(key, f"reconstruction.{key} must be 'auto' or [t_start, t_end] in s, got {_describe(v)}", S)
        a, b = float(v[0]), float(v[1])
        if not a < b:
            raise M.err(key, f"reconstruction.{key} [{a:g}, {b:g}]: t_start must be before t_end", S)
        n = int(np.count_nonzero((t >= a) & (t <= b)))
        if n < 2:
            raise M.err(key, f"reconstruction.{key} [{a:g}, {b:g}] s holds {n} IMU sample(s), needs at least 2 "
                             f"({ispan})", S)
        return [a, b]

    stationary = M.get(rc, "stationary", None, "auto", where=S)
    if stationary != "auto":
        stationary = window("stationary", stationary)
    lowpass = M.get(rc, "lowpass_hz", None, None, where=S)
    if lowpass is not None:
        if not _number(lowpass) or lowpass <= 0:
            raise M.err("lowpass_hz", f"reconstruction.lowpass_hz must be a positive number (Hz) or absent, "
                                      f"got {_describe(lowpass)}", S)
        if len(t) < MIN_LOWPASS_SAMPLES:
            raise M.err("lowpass_hz", f"reconstruction.lowpass_hz needs an IMU log of at least {MIN_LOWPASS_SAMPLES} "
                                      f"samples (a zero-phase 2nd-order filter); {imu.file.name} has {len(t)}", S)
        nyquist = 0.5 / float(np.median(np.diff(t)))
        if lowpass >= nyquist:
            raise M.err("lowpass_hz", f"reconstruction.lowpass_hz = {lowpass:g} Hz is at or above the IMU's "
                                      f"Nyquist frequency ({nyquist:.4g} Hz, half its {2 * nyquist:.4g} Hz "
                                      "median rate): no filter can do that; lower it or leave it out", S)
        lowpass = float(lowpass)
    end = M.get(rc, "end_at_rest", None, "auto", where=S)
    if not (end == "auto" or isinstance(end, bool)):
        end = window("end_at_rest", end)
        if isinstance(stationary, list) and end[0] <= stationary[1]:
            raise M.err("end_at_rest", f"reconstruction.end_at_rest [{end[0]:g}, {end[1]:g}] must start after the "
                                       f"stationary window ends ({stationary[1]:g} s)", S)
    bias = M.get(rc, "gyro_bias", None, "stationary", where=S)
    if not (bias in ("stationary", "none") or _number(bias)):
        raise M.err("gyro_bias", f"reconstruction.gyro_bias must be 'stationary', 'none' or a number (rad/s), "
                                 f"got {_describe(bias)}", S)
    if _number(bias) and abs(bias) > MAX_GYRO_BIAS:
        raise M.err("gyro_bias", f"reconstruction.gyro_bias = {bias:g} rad/s is beyond any MEMS gyro's range "
                                 f"(|bias| <= {MAX_GYRO_BIAS:g} rad/s = 2000 deg/s); the unit is rad/s", S)
    at_rest = M.get(rc, "at_rest", bool, True, where=S)
    return Reconstruction(method=method, stationary=stationary, lowpass_hz=lowpass, end_at_rest=end,
                          gyro_bias=bias if isinstance(bias, str) else float(bias), at_rest=at_rest)
