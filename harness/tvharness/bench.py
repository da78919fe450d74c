"""Benchmarks of the FMU from Python: the harness's runner against scipy, fmpy's control
loop against an honest baseline, and the sweep's throughput.

``python -m tvharness bench --fmu dist/TrackedVehicle.fmu --out docs/benchmarks.md``

1. **Runner vs scipy.** The paper's right turn (4/2 rad/s, 10 s) with outputs every
   10 ms, through :meth:`tvharness.fmu.FmuRunner.simulate` (all 13 outputs, and
   X, Y, psi only), side by side with scipy's LSODA on :mod:`tvharness.refmodel`'s
   pure-Python right-hand side of the same model, at the FMU default solver's
   tolerances (rtol 1e-6, atol 1e-9; and at scipy's defaults, less accurate, for
   reference). The runs alternate; medians. Also the runner's fast final-values path
   (:meth:`~tvharness.fmu.FmuRunner.final`: one ``fmi2DoStep``).
2. **fmpy control loop.** The way a model-predictive controller drives the FMU with
   fmpy's public API: per step ``setReal`` 2 inputs, ``doStep``, ``getReal`` 13
   outputs. The *baseline* is the same loop where the FMU does no model work:
   ``--baseline-fmu`` a trivial FMU (e.g. a Feedthrough FMU: its first two Real inputs
   set, 13 reads of its Real outputs); without one, the same instance with ``doStep``
   replaced by a zero-variable ``fmi2SetReal`` and the 13 outputs replaced by 13
   parameters (stored values, which the FMU returns without evaluating the model).
   The old baseline (only ``doStep`` replaced, the 13 output reads kept) is shown for
   comparison: it counts the outputs' evaluation as fmpy overhead.
3. **Sweep throughput.** 10,000 Monte-Carlo cases of the 10-s right turn at 10-ms
   steps (``--big-sweep``) through :func:`tvharness.sweep.run_sweep`, with 1 and with
   2 local worker processes, timed end to end (worker start, the FMU's extraction,
   rows written to Parquet) and in steady state (from the first to the last chunk of
   rows); the default stepping (one ``fmi2DoStep`` per case) and ``stepping =
   "comm_step"`` (one ``fmi2DoStep`` per 10-ms step, the sweep's algorithm before the
   fast path). ``--compare-with DIR`` also times another checkout's harness (``DIR``
   holds its ``tvharness`` package) on the same sweep through the command line,
   alternating with this one.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import textio
from . import refmodel
from . import sweep as sw
from .fmu import FmuRunner, Plan
from .fmu.variables import parameters, read_description
from .manoeuvres import manoeuvre

MANOEUVRE = "right_turn"
DURATION = 10.0
DT_OUT = 0.01
N_OUT = 13


# ---------------------------------------------------------------------------
# machine description
# ---------------------------------------------------------------------------

def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import fmpy
    import numpy
    import scipy

    return {
        "cpu": cpu,
        "nproc": os.cpu_count(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "fmpy": fmpy.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }


def _median_pair(fa, fb, repeats: int):
    """Run ``fa`` and ``fb`` alternately ``repeats`` times (after one warm-up each); medians."""
    fa(), fb()
    a, b = [], []
    for _ in range(repeats):
        a.append(fa())
        b.append(fb())
    return statistics.median(a), statistics.median(b)


# ---------------------------------------------------------------------------
# 1: the runner against scipy's LSODA on a Python right-hand side
# ---------------------------------------------------------------------------

def runner_vs_scipy(fmu: Path, repeats: int = 15) -> dict:
    import numpy as np
    from scipy.integrate import solve_ivp


    wl, wr = manoeuvre(MANOEUVRE)
    t = np.round(np.arange(0.0, DURATION + DT_OUT / 2, DT_OUT), 10)
    uL, uR = np.full_like(t, wl), np.full_like(t, wr)
    p = {**refmodel.PAPER_PARAMETERS, "traction_law": 0, "coupling": True}
    f, _ = refmodel.rhs_factory(p)
    # the same model on both sides: refmodel is the paper's lateral law (lateral_law = 0)
    law = {"lateral_law": 0} if "lateral_law" in parameters(fmu) else {}
    x0 = [p["X0"], p["Y0"], p["psi0"], p["V0"], 0.0, 0.0]
    held = (lambda _t: wl), (lambda _t: wr)

    def lsoda(rtol, atol):
        sol = solve_ivp(f, (0.0, DURATION), x0, method="LSODA", t_eval=t, args=held, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol

    def timed(fn):
        def run():
            t0 = time.perf_counter()
            fn()
            return time.perf_counter() - t0
        return run

    ref = lsoda(1e-11, 1e-13)
    out = {}
    with FmuRunner(fmu) as r:
        res = r.simulate(t, uL, uR, params=law)
        fmu13, ls6 = _median_pair(timed(lambda: r.simulate(t, uL, uR, params=law)),
                                  timed(lambda: lsoda(1e-6, 1e-9)), repeats)
        fmu3, ls3 = _median_pair(timed(lambda: r.simulate(t, uL, uR, params=law, outputs=("X", "Y", "psi"))),
                                 timed(lambda: lsoda(1e-3, 1e-6)), repeats)
        fin = timed(lambda: r.final(Plan.constant(wl, wr, DURATION), params=law, outputs=("X", "Y", "psi")))
        one = statistics.median(fin() for _ in range(repeats + 1))
    s6, s3 = lsoda(1e-6, 1e-9), lsoda(1e-3, 1e-6)

    def err(x, y):
        return float(np.hypot(x - ref.y[0], y - ref.y[1]).max())

    out.update(points=len(t), fmu13=fmu13, fmu3=fmu3, fmu_final=one, lsoda6=ls6, lsoda3=ls3,
               err_fmu=err(res["X"], res["Y"]), err_lsoda6=err(s6.y[0], s6.y[1]),
               err_lsoda3=err(s3.y[0], s3.y[1]), nfev6=int(s6.nfev), nfev3=int(s3.nfev))
    return out


# ---------------------------------------------------------------------------
# 2: fmpy's control loop and its baseline
# ---------------------------------------------------------------------------

class _FmpyInstance:
    """An FMU through fmpy's public API (FMU2Slave), initialized, ready to step."""

    def __init__(self, path: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="bench")
        self.s.instantiate()
        reals = [v for v in self.md.modelVariables if v.type == "Real"]
        self.inputs = [v.valueReference for v in reals if v.causality == "input"][:2]
        outs = [v.valueReference for v in reals if v.causality == "output"]
        params = [v.valueReference for v in reals if v.causality == "parameter"]
        if len(self.inputs) < 2 or not outs:
            raise ValueError(f"{path}: the loop needs two Real inputs and a Real output")
        self.outputs = [outs[i % len(outs)] for i in range(N_OUT)]
        self.params = [params[i % len(params)] for i in range(N_OUT)] if params else self.outputs

    def start(self):
        s = self.s
        s.reset()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()

    def close(self):

        try:
            self.s.terminate()
            self.s.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


def _fmpy_loop(inst: _FmpyInstance, h: float, u, model: bool, reads) -> float:

    s = inst.s
    n = int(round(DURATION / h))
    inst.start()
    in_vr = inst.inputs
    if model:
        step = s.doStep
    else:
        vr0, v0, comp, set_real = (ctypes.c_uint * 1)(), (ctypes.c_double * 1)(), s.component, s.fmi2SetReal

        def step(t, dt):  # the same depth as FMU2Slave.doStep -> fmi2DoStep -> fmpy's status check
            set_real(comp, vr0, 0, v0)
    t0 = time.perf_counter()
    for i in range(n):
        s.setReal(in_vr, u)
        step(i * h, h)
        s.getReal(reads)
    return time.perf_counter() - t0


def fmpy_loop(fmu: Path, baseline_fmu: Path | None = None, steps=(0.001, 0.01), repeats: int = 7) -> list[dict]:

    u = list(manoeuvre(MANOEUVRE))
    inst = _FmpyInstance(fmu)
    base = _FmpyInstance(baseline_fmu) if baseline_fmu else None
    rows = []
    try:
        for h in steps:
            def full():
                return _fmpy_loop(inst, h, u, True, inst.outputs)

            def honest():
                if base is not None:
                    return _fmpy_loop(base, h, [0.0, 0.0], True, base.outputs)
                return _fmpy_loop(inst, h, u, False, inst.params)

            def old():
                return _fmpy_loop(inst, h, u, False, inst.outputs)
            full(), honest(), old()
            a, b, c = [], [], []
            for _ in range(repeats):
                a.append(full())
                b.append(honest())
                c.append(old())
            tf, tb, to = (statistics.median(x) for x in (a, b, c))
            rows.append(dict(h=h, steps=int(round(DURATION / h)), t_full=tf, t_base=tb, t_old=to,
                             share=(tf - tb) / tb, share_old=(tf - to) / to))
    finally:
        inst.close()
        if base is not None:
            base.close()
    return rows


# ---------------------------------------------------------------------------
# 3: sweep throughput
# ---------------------------------------------------------------------------

def bench_definition(n_cases: int, seed: int = 1, stepping: str = "segments") -> dict:
    return {
        "sweep": {"duration": DURATION, "comm_step": 0.01, "samples": n_cases, "seed": seed, "stepping": stepping},
        "parameters": {
            "m": {"dist": "normal", "mean": 1.7, "std": 0.1, "min": 1.4, "max": 2.0},
            "mu_y": {"dist": "uniform", "low": 0.45, "high": 0.65},
            "V0": {"dist": "uniform", "low": 0.0, "high": 0.3},
            # the paper's lateral law: the same model work as the figures measured before
            # the fast path (law 1, the FMU's default since, costs ~5x more per case)
            "lateral_law": 0,
        },
        "inputs": {"manoeuvres": [MANOEUVRE]},
    }


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _own_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime + _children_cpu()


def _machine_busy() -> float:
    """CPU seconds the whole machine has been busy (all CPUs), from /proc/stat (NaN without it)."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return float("nan")
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


#: a run is *quiet* when other jobs used less than this many CPUs on average during it
QUIET = 0.1


def wait_idle(max_s: float, window: float = 3.0) -> bool:
    """Wait (at most ``max_s`` seconds) until the machine is idle: less than QUIET CPUs busy over
    ``window`` seconds. False when it did not become idle (or /proc/stat is not there)."""
    end = time.monotonic() + max_s
    while True:
        b0, t0 = _machine_busy(), time.monotonic()
        time.sleep(window)
        busy = (_machine_busy() - b0) / (time.monotonic() - t0)
        if busy < QUIET:
            return True
        if busy != busy or time.monotonic() > end:  # NaN: no /proc/stat
            return False


def _one_sweep(fmu: Path, n_cases: int, workers: int, seed: int, stepping: str) -> dict:

    spec = sw.parse_spec(bench_definition(n_cases, seed, stepping))
    cpu0, own0, busy0, self0 = _children_cpu(), _own_cpu(), _machine_busy(), time.process_time()
    with tempfile.TemporaryDirectory(prefix="tvbench-") as d:
        t0 = time.perf_counter()
        res = sw.run_sweep(spec, fmu, Path(d) / "bench.parquet", workers=workers, progress=False)
        wall = time.perf_counter() - t0
    parent = time.process_time() - self0  # this process: cases, rows, output (the workers: cpu)
    cpu = _children_cpu() - cpu0  # the pool's processes are joined when run_sweep returns
    others = max(0.0, (_machine_busy() - busy0) - (_own_cpu() - own0)) / wall
    if res.interrupted:  # Ctrl-C or SIGTERM reached the sweep: the benchmark stops too
        raise KeyboardInterrupt
    if res.n_failed or res.n_run != n_cases:
        raise RuntimeError(f"benchmark sweep: {res.n_failed} failed, {res.n_run}/{n_cases} run")
    return dict(wall=wall, cpu=cpu, steady=res.timeline["steady_rate"], ready=res.timeline["ready"], others=others,
                parent=parent, after=res.wall_s - res.timeline["last_rows"])


def sweep_throughput(fmu: Path, n_cases: int, workers=(1, 2), repeats: int = 3, seed: int = 1,
                     steppings=("segments",), idle_s: float = 0.0) -> list[dict]:
    """The same sweep with each worker count and stepping, alternating ``repeats`` times; medians.
    ``idle_s``: before each run wait up to this long for the machine to be idle (shared machines)."""
    runs: dict[tuple, list[dict]] = {(s, w): [] for s in steppings for w in workers}
    for _ in range(repeats):
        for key in runs:
            if idle_s > 0:
                wait_idle(idle_s)
            runs[key].append(_one_sweep(fmu, n_cases, key[1], seed, key[0]))
    out = []
    for (s, w), v in runs.items():
        walls = [x["wall"] for x in v]
        quiet = [x for x in v if x["others"] < QUIET]
        out.append(dict(stepping=s, workers=w, cases=n_cases, runs=len(v), wall=statistics.median(walls),
                        best=min(walls), cpu=statistics.median(x["cpu"] for x in v),
                        steady=statistics.median(x["steady"] for x in v),
                        ready=statistics.median(x["ready"] for x in v),
                        parent=statistics.median(x["parent"] for x in v),
                        after=statistics.median(x["after"] for x in v),
                        others=statistics.median(x["others"] for x in v),
                        quiet=len(quiet),
                        quiet_wall=statistics.median(x["wall"] for x in quiet) if quiet else float("nan"),
                        quiet_steady=statistics.median(x["steady"] for x in quiet) if quiet else float("nan"),
                        rate=n_cases / statistics.median(walls)))
    return out


def cli_sweeps(fmu: Path, n_cases: int, other: Path, workers=(1, 2), repeats: int = 3, seed: int = 1,
               idle_s: float = 0.0) -> list[dict]:
    """``python -m tvharness sweep`` of this checkout and of ``other`` (a folder holding a
    ``tvharness`` package), each timed end to end as a process, alternating."""

    mine = Path(__file__).resolve().parents[1]
    runs: dict[tuple, list[tuple[float, float]]] = {(lbl, w): [] for lbl in ("this", "other") for w in workers}
    with tempfile.TemporaryDirectory(prefix="tvbench-cli-") as d:
        spec = Path(d) / "bench.json"
        defn = bench_definition(n_cases, seed)
        del defn["sweep"]["stepping"]  # an older harness may not know the key
        textio.write_json(spec, defn)
        for r in range(repeats):
            for (lbl, w) in runs:
                out = Path(d) / f"{lbl}-{w}-{r}.parquet"
                env = dict(os.environ, PYTHONPATH=str(mine if lbl == "this" else other))
                cmd = [sys.executable, "-m", "tvharness", "sweep", str(spec), "--fmu", str(fmu.resolve()), "--out", str(out),
                       "--workers", str(w), "--no-progress"]
                if idle_s > 0:
                    wait_idle(idle_s)
                own0, busy0 = _own_cpu(), _machine_busy()
                t0 = time.perf_counter()
                p = subprocess.run(cmd, env=env, cwd=d, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                runs[(lbl, w)].append((wall, max(0.0, (_machine_busy() - busy0) - (_own_cpu() - own0)) / wall))
                if p.returncode != 0:
                    raise RuntimeError(f"{' '.join(cmd)} (PYTHONPATH {env['PYTHONPATH']}): exit {p.returncode}\n"
                                       f"{p.stderr[-2000:]}")
    return [dict(which=lbl, workers=w, cases=n_cases, runs=len(v), wall=statistics.median(x[0] for x in v),
                 best=min(x[0] for x in v), others=statistics.median(x[1] for x in v)) for (lbl, w), v in runs.items()]


# ---------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------

def render(m: dict, info: dict, rs: dict | None, loop: list[dict], tp: list[dict], cli: list[dict],
           repeats: int, cmd: str, baseline: str, other: str = "the other checkout") -> str:
    """The Markdown of docs/benchmarks.md: the machine and FMU, then a section per benchmark run."""
    L = []
    add = L.append
    add("# Benchmarks: the FMU from Python")
    add("")
    add(f"Generated by `{cmd}` on {m['date']}; `make bench` runs `python -m tvharness bench --fmu "
        "dist/TrackedVehicle.fmu --baseline-fmu dist/Feedthrough.fmu --out docs/benchmarks.md` (the fmpy loop's "
        "baseline: the trivial Feedthrough FMU; no comparison with another checkout).")
    add("")
    add(f"Machine: {m['cpu']}, {m['nproc']} logical CPUs, {m['os']}; Python {m['python']}, fmpy {m['fmpy']}, "
        f"numpy {m['numpy']}, scipy {m['scipy']}. The machine may be shared with other jobs: figures are "
        "medians, and what is compared runs alternately in the same run. Load average (1 min) before / "
        f"after the run: {m['load_before']:.2f} / {m['load_after']:.2f}.")
    add("")
    add(f"FMU: `{info['name']}`, sha256 `{info['sha'][:16]}…`, GUID `{info['guid']}`.")
    add("")
    if rs:
        _render_runner(add, rs, repeats)
    if loop:
        _render_loop(add, loop, repeats, baseline)
    if tp:
        _render_sweep(add, m, tp)
    if cli:
        _render_cli(add, cli, other)
    return "\n".join(L)


def _render_runner(add, rs: dict, repeats: int) -> None:
    add("## The runner against scipy (a 10-s manoeuvre, outputs every 10 ms)")
    add("")
    add(f"The paper's right turn (4/2 rad/s, 10 s), {rs['points']} output points. "
        "`FmuRunner.simulate` (`tvharness.fmu`: one `fmi2DoStep` and one `fmi2GetReal` of the "
        "requested outputs per output point, ctypes arrays built once) against `scipy.integrate.solve_ivp("
        "method=\"LSODA\", t_eval=...)` on `tvharness.refmodel`'s pure-Python right-hand side of the same "
        f"equations. Medians of {repeats} alternating runs. *Error*: the largest position error over the "
        "run against LSODA at rtol 1e-11.")
    add("")
    add("| what | time [ms] | vs LSODA at the FMU's tolerances | error [m] |")
    add("|---|---:|---:|---:|")
    r6 = rs["lsoda6"]
    add(f"| `FmuRunner.simulate`, all 13 outputs (default solver) | {rs['fmu13'] * 1e3:.2f} | "
        f"{rs['fmu13'] / r6:.2f}× | {rs['err_fmu']:.1e} |")
    add(f"| `FmuRunner.simulate`, X, Y, psi | {rs['fmu3'] * 1e3:.2f} | {rs['fmu3'] / r6:.2f}× | |")
    add(f"| LSODA, rtol 1e-6, atol 1e-9 (the FMU default solver's), {rs['nfev6']} evaluations | "
        f"{r6 * 1e3:.2f} | 1.00× | {rs['err_lsoda6']:.1e} |")
    add(f"| LSODA, rtol 1e-3, atol 1e-6 (scipy's defaults), {rs['nfev3']} evaluations | "
        f"{rs['lsoda3'] * 1e3:.2f} | {rs['lsoda3'] / r6:.2f}× | {rs['err_lsoda3']:.1e} |")
    add(f"| `FmuRunner.final` (final values only: one `fmi2DoStep` of 10 s) | {rs['fmu_final'] * 1e3:.2f} | "
        f"{rs['fmu_final'] / r6:.2f}× | |")
    add("")
    ratio = rs["fmu13"] / r6
    add(f"Target (issue 9): the 10-s manoeuvre with 10-ms output through the runner at most 0.5× LSODA "
        f"on the Python right-hand side: **{ratio:.2f}×, {'met' if ratio <= 0.5 else 'NOT met'}**.")
    add("")


def _render_loop(add, loop: list, repeats: int, baseline: str) -> None:
    add("## fmpy control loop: what the model adds to fmpy's call overhead")
    add("")
    add("Per step, through fmpy's public `FMU2Slave` API: `setReal` of the 2 inputs, `doStep`, `getReal` of "
        f"13 outputs; the 10-s right turn. *Baseline*: {baseline} *Old baseline*: the same instance with only "
        "`doStep` replaced (it keeps the 13 output reads, whose evaluation is model work). *Model share* = "
        f"(loop − baseline) / baseline. Medians of {repeats} alternating runs.")
    add("")
    add("| comm. step | steps | loop [ms] | baseline [ms] | model share | old baseline [ms] | share vs old baseline |")
    add("|---|---:|---:|---:|---:|---:|---:|")
    for r in loop:
        add(f"| {r['h'] * 1e3:g} ms | {r['steps']} | {r['t_full'] * 1e3:.1f} | {r['t_base'] * 1e3:.1f} | "
            f"{r['share'] * 100:.0f} % | {r['t_old'] * 1e3:.1f} | {r['share_old'] * 100:.0f} % |")
    add("")


def _render_sweep(add, m: dict, tp: list) -> None:
    add("## Sweep throughput")
    add("")
    add("Monte-Carlo cases of the 10-s right turn at 10-ms communication steps (m, mu_y, V0 sampled), "
        "`tvharness.sweep.run_sweep` with local worker processes, timed end to end (worker start, the FMU "
        "loaded in each worker, rows written to Parquet) and in steady state (cases per second once every worker is "
        "ready; *ready*: seconds until then). *stepping*: `segments` (the default: one `fmi2DoStep` per case) "
        "or `comm_step` (one `fmi2DoStep` per 10 ms, as the sweep ran before the fast path). The runs "
        "alternate. *CPUs used* = worker CPU time / wall time; *other jobs* = the CPUs the rest of the machine "
        "used meanwhile (from /proc/stat, median): a run is *quiet* when they used less than "
        f"{QUIET:g} CPU. Where the end-to-end time goes: *ready* (worker start), the steady state, *close* "
        "(seconds from the last rows to the return: stopping the workers, writing the Parquet file); "
        "*parent CPU*: the sweep process's own CPU time (FMU extraction, its own instance, receiving and "
        "writing the rows), which competes with the workers for the 2 CPUs.")
    add("")
    add("| stepping | workers | cases | runs | wall, median [s] | wall, best [s] | cases/s (median) | "
        "speed-up vs 1 worker | ready [s] | steady-state cases/s | steady-state speed-up | worker CPU [s] | "
        "close [s] | parent CPU [s] | CPUs used | other jobs [CPUs] | quiet runs |")
    add("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    one = {(r["stepping"], r["cases"]): r for r in tp if r["workers"] == 1}
    for r in tp:
        o = one.get((r["stepping"], r["cases"]))
        su = f"{o['wall'] / r['wall']:.2f}×" if o else "–"
        ss = f"{r['steady'] / o['steady']:.2f}×" if o else "–"
        add(f"| {r['stepping']} | {r['workers']} | {r['cases']} | {r['runs']} | {r['wall']:.2f} | {r['best']:.2f} | "
            f"{r['rate']:.0f} | {su} | {r['ready']:.2f} | {r['steady']:.0f} | {ss} | {r['cpu']:.2f} | "
            f"{r['after']:.3f} | {r['parent']:.2f} | {r['cpu'] / r['wall']:.2f} | {r['others']:.2f} | {r['quiet']} |")
    add("")
    seg = {r["workers"]: r for r in tp if r["stepping"] == "segments" and r["cases"] == max(x["cases"] for x in tp)}
    old = {r["workers"]: r for r in tp if r["stepping"] == "comm_step" and r["cases"] == max(x["cases"] for x in tp)}
    if 1 in seg and 2 in seg:
        e2e = seg[1]["wall"] / seg[2]["wall"]
        st = seg[2]["steady"] / seg[1]["steady"]
        line = (f"Target (issue 9): 2 workers at least 1.85× faster than 1: **{e2e:.2f}× end to end, "
                f"{st:.2f}× in steady state** (medians of all runs, on {m['nproc']} logical CPUs; other jobs "
                f"used {seg[2]['others']:.2f} CPUs during the 2-worker runs)")
        if seg[1]["quiet"] and seg[2]["quiet"]:
            line += (f"; quiet runs only ({seg[1]['quiet']} and {seg[2]['quiet']} of {seg[1]['runs']}): "
                     f"**{seg[1]['quiet_wall'] / seg[2]['quiet_wall']:.2f}× end to end, "
                     f"{seg[2]['quiet_steady'] / seg[1]['quiet_steady']:.2f}× in steady state**")
        else:
            line += "; no quiet run of both worker counts: re-run `make bench` on an idle machine"
        add(line + ".")
        add("")
        add(f"End to end includes the start of the worker processes (*ready*: spawned interpreters that import "
            f"numpy, fmpy and the harness and load the FMU): {seg[2]['ready']:.2f} s of the "
            f"{seg[2]['wall']:.2f}-s two-worker run, a fixed cost that longer sweeps amortise (they approach the "
            "steady-state figure). The sweep starts its workers before it extracts the FMU and opens the output, "
            "so they boot while it prepares, and its automatic chunks shrink towards the end so both workers "
            "finish together. `fork` would start workers in ~0.02 s but is not safe in a multi-threaded "
            "parent (numpy's and pyarrow's thread pools), so the sweep spawns; a `forkserver` (one boot, then "
            "forks) is not used: it outlives the sweep in the calling process and leaves its socket folder "
            "behind after a `kill -9`.")
    if 1 in seg and 1 in old:
        add(f"One worker, the fast path against the stepped path in this run: "
            f"**{old[1]['wall'] / seg[1]['wall']:.2f}×** faster ({old[1]['wall']:.2f} s → {seg[1]['wall']:.2f} s).")
    add("")


def _render_cli(add, cli: list, other: str) -> None:
    add("## Against another checkout, through the command line")
    add("")
    add(f"`python -m tvharness sweep` on the same definition (the {cli[0]['cases']:,} Monte-Carlo cases above), each "
        "run a new process timed end to end (interpreter start and imports included), this checkout and "
        f"*other* = {other} alternating.")
    add("")
    add("| harness | workers | cases | runs | wall, median [s] | wall, best [s] | other jobs [CPUs] |")
    add("|---|---:|---:|---:|---:|---:|---:|")
    for r in cli:
        add(f"| {r['which']} | {r['workers']} | {r['cases']} | {r['runs']} | {r['wall']:.2f} | {r['best']:.2f} | "
            f"{r['others']:.2f} |")
    add("")
    by = {(r["which"], r["workers"]): r for r in cli}
    for w in sorted({r["workers"] for r in cli}):
        if ("this", w) in by and ("other", w) in by:
            add(f"- {w} worker(s): this checkout **{by[('other', w)]['wall'] / by[('this', w)]['wall']:.2f}×** "
                "faster than the other (medians).")
    add("")


def fmu_info(fmu: Path) -> dict:
    md = read_description(fmu).md
    return {"name": fmu.name, "sha": hashlib.sha256(fmu.read_bytes()).hexdigest(), "guid": md.guid}
