"""Priors of the calibration's free parameters (the MAP estimate; docs/calibrate.md "Priors").

A prior is lognormal, ``{ median = M, factor = F }``: ``M x/÷ F`` is the ~95 % range (the
standard deviation of ``ln theta`` is ``ln(F) / 1.96``), or normal, ``{ mean = M, sd = S }``;
each with a ``source``, and optionally hard bounds ``min``/``max`` (a parameter's default
bounds when the definition gives none). It adds one residual to the least squares:
``(ln theta - ln M) / sigma`` or ``(theta - M) / S``.

The shipped table (:data:`DEFAULT_TABLE`, ``priors.toml`` beside this module) has the
vehicle's priors (``[vehicles.<key>]``, chosen by the runs' vehicle name) and each
terrain's (``[terrains.<key>]``, chosen by the runs' provenance terrain or the definition's
``terrain``). A definition's ``[priors]`` table (and a terrain group's) overrides entries,
``name = "none"`` removes one, ``defaults = false`` leaves the shipped table out.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

#: the shipped table
DEFAULT_TABLE = Path(__file__).with_name("priors.toml")
TABLE_FORMAT = "tvharness-priors/1"
#: the two-sided 95 % quantile of the normal distribution
Z95 = 1.959963984540054
ENTRY_KEYS = ("median", "factor", "mean", "sd", "source", "min", "max")


@dataclass(frozen=True)
class Prior:
    """One parameter's prior (see the module doc)."""

    name: str
    kind: str                 # "lognormal" | "normal"
    center: float             # the median (lognormal) or the mean (normal)
    spread: float             # the factor (lognormal, > 1) or the sd (normal, > 0)
    source: str
    lo: float | None = None   # hard bounds: the default bounds
    hi: float | None = None
    origin: str = ""          # where it came from: "vehicle husky_a200", "terrain ice", "definition"

    @property
    def sigma(self) -> float:
        """The standard deviation of ln(theta) (lognormal) or of theta (normal)."""
        return math.log(self.spread) / Z95 if self.kind == "lognormal" else self.spread

    @property
    def median(self) -> float:
        return self.center

    def residual(self, theta: float) -> float:
        """The prior's residual at ``theta`` (a large finite value for a lognormal's theta <= 0)."""
        if self.kind == "lognormal":
            if not theta > 0:
                return -1e6
            return (math.log(theta) - math.log(self.center)) / self.sigma
        return (theta - self.center) / self.sigma

    def interval95(self) -> tuple[float, float]:
        if self.kind == "lognormal":
            return self.center / self.spread, self.center * self.spread
        return self.center - Z95 * self.spread, self.center + Z95 * self.spread

    def text(self) -> str:
        if self.kind == "lognormal":
            return f"lognormal, median {self.center:g} x/÷ {self.spread:g}"
        return f"normal, {self.center:g} ± {self.spread:g} (sd)"

    def as_dict(self) -> dict:
        d = {"kind": self.kind, ("median" if self.kind == "lognormal" else "mean"): self.center,
             ("factor" if self.kind == "lognormal" else "sd"): self.spread, "source": self.source,
             "origin": self.origin}
        if self.lo is not None:
            d["min"] = self.lo
        if self.hi is not None:
            d["max"] = self.hi
        return d


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_entry(name: str, v, where: str, origin: str, need_source: bool = True) -> Prior | None:
    """A prior from its table entry (``"none"``: no prior). InputError naming ``where``."""
    if v == "none":
        return None
    if not isinstance(v, dict):
        raise InputError(f"{where} {name}: a prior is {{ median = , factor = , source = }} or "
                         f"{{ mean = , sd = , source = }} (or \"none\"), not {v!r}")
    for k in v:
        if k not in ENTRY_KEYS:
            raise InputError(f"{where} {name}: unknown key '{k}' (known: {', '.join(ENTRY_KEYS)})")
    for k in ("median", "factor", "mean", "sd", "min", "max"):
        if k in v and not _num(v[k]):
            raise InputError(f"{where} {name}.{k} = {v[k]!r}: a finite number")
    src = v.get("source")
    if need_source and not (isinstance(src, str) and src.strip()):
        raise InputError(f"{where} {name}: give its source (source = \"...\": a datasheet, a table, a paper)")
    lognormal = "median" in v or "factor" in v
    normal = "mean" in v or "sd" in v
    if lognormal == normal:
        raise InputError(f"{where} {name}: give either median and factor (lognormal) or mean and sd (normal)")
    if lognormal:
        if "median" not in v or "factor" not in v:
            raise InputError(f"{where} {name}: a lognormal prior needs both median and factor")
        if not v["median"] > 0:
            raise InputError(f"{where} {name}.median = {v['median']!r}: must be > 0 (a lognormal prior)")
        if not v["factor"] > 1:
            raise InputError(f"{where} {name}.factor = {v['factor']!r}: must be > 1 (median x/÷ factor is the "
                             "95 % range)")
        kind, c, s = "lognormal", float(v["median"]), float(v["factor"])
    else:
        if "mean" not in v or "sd" not in v:
            raise InputError(f"{where} {name}: a normal prior needs both mean and sd")
        if not v["sd"] > 0:
            raise InputError(f"{where} {name}.sd = {v['sd']!r}: must be > 0")
        kind, c, s = "normal", float(v["mean"]), float(v["sd"])
    lo, hi = v.get("min"), v.get("max")
    if lo is not None and hi is not None and not lo < hi:
        raise InputError(f"{where} {name}: min ({lo:g}) must be below max ({hi:g})")
    for b, what in ((lo, "min"), (hi, "max")):
        if b is not None and not (b <= c if what == "min" else b >= c):
            raise InputError(f"{where} {name}.{what} = {b:g} excludes the prior's centre {c:g}")
    return Prior(name, kind, c, s, str(src or ""), None if lo is None else float(lo),
                 None if hi is None else float(hi), origin)


@dataclass
class Table:
    """The shipped table, parsed: ``vehicles`` {key: (match strings, {name: Prior})},
    ``terrains`` {key: {name: Prior}}."""

    path: Path
    vehicles: dict
    terrains: dict

    def vehicle_priors(self, vehicle_name: str) -> tuple[str | None, dict]:
        """``(key, priors)`` of the first vehicle whose match strings the name contains."""
        low = (vehicle_name or "").lower()
        for key, (match, pri) in self.vehicles.items():
            if any(m.lower() in low for m in match):
                return key, pri
        return None, {}

    def terrain_priors(self, terrain: str | None) -> dict:
        return self.terrains.get((terrain or "").lower(), {})


def load_table(path=DEFAULT_TABLE) -> Table:
    """The priors table (InputError for a broken one)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read the priors table ({e})") from None
    if data.get("format") != TABLE_FORMAT:
        raise InputError(f"{path}: format {data.get('format')!r}, expected '{TABLE_FORMAT}'")
    vehicles, terrains = {}, {}
    for key, tab in (data.get("vehicles") or {}).items():
        match = tab.get("match", [key])
        match = [match] if isinstance(match, str) else list(match)
        pri = {n: parse_entry(n, v, f"{path} [vehicles.{key}]", f"vehicle {key}")
               for n, v in tab.items() if n not in ("match", "description")}
        vehicles[key] = (match, {n: p for n, p in pri.items() if p is not None})
    for key, tab in (data.get("terrains") or {}).items():
        pri = {n: parse_entry(n, v, f"{path} [terrains.{key}]", f"terrain {key}") for n, v in tab.items()
               if n != "description"}
        terrains[key.lower()] = {n: p for n, p in pri.items() if p is not None}
    return Table(path, vehicles, terrains)


def resolve(names, table: Table | None, vehicle_name: str, terrain: str | None, overrides: list) -> dict:
    """``{parameter: Prior or None}`` for ``names``: the table's vehicle and terrain entries
    (``table`` None: none), then each override table in order (``{name: Prior or None}``,
    None removing a prior)."""
    out = {}
    base = {}
    if table is not None:
        base.update(table.vehicle_priors(vehicle_name)[1])
        base.update(table.terrain_priors(terrain))
    for n in names:
        out[n] = base.get(n)
        for ov in overrides:
            if n in ov:
                out[n] = ov[n]
    return out
