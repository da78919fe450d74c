"""``tvharness track``: closed-loop path tracking around the Co-Simulation FMU as the plant,
a linear time-varying MPC (predictions from the FMU's Model Exchange derivatives, QP by
OSQP) against a pure-pursuit baseline on the same paths (docs/track.md).

- :mod:`.paths` -- path specs (format: docs/track.md), the sampled path, progress along it;
- :mod:`.plant` -- the plant (:class:`tvharness.fmu.FmuRunner`, one ``fmi2DoStep``
  per period), the steady-state identification both controllers share, reachability;
- :mod:`.mpc` -- the MPC; :mod:`.purepursuit` -- the baseline;
- :mod:`.loop` -- the closed loop and the figures of a run; :mod:`.report` -- the report;
- :mod:`.tuning` -- the tuning defaults and the keys a path spec may override.

:func:`track` runs the controllers on each path, on one :class:`tvharness.fmu.Fmu` (the
file extracted once: the plant's Co-Simulation instance, which also identifies the
vehicle, and the MPC's Model Exchange instance). The command is
:mod:`tvharness.commands.track`. Exit codes: 0 done; 2 a bad input: a path spec that is not a valid path, an unreachable
path, an FMU without what the tracker needs, or an infeasible MPC problem (a QP that
OSQP did not solve: the run falls back visibly, the report lists the periods, then the
command exits 2).
"""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..fmu import BadFmuError, Fmu, check_fmu, describe_me
from ..fmu.variables import check_parameters
from .envelope import check_limits
from .loop import run_closed_loop
from .mpc import Mpc
from .paths import load_path
from .plant import CoSimPlant, check_reachable, identify
from .purepursuit import PurePursuit
from .tuning import mpc_tuning, pp_tuning


def track(specs, fmu, controllers=("mpc", "pp"), params=None, mpc_over=None, pp_over=None,
          keep_predictions: int = 20, progress=None):
    """Run the controllers on each path; ``{name: (TrackPath, [Run], Capability)}``.
    InputError (before anything runs) on a bad path spec, FMU or parameter."""
    params = dict(params or {})
    paths = []
    names = set()
    for s in specs:
        p = load_path(s)
        if p.name in names:
            raise InputError(f"{s}: a second path named '{p.name}' (give one a 'name')")
        names.add(p.name)
        paths.append(p)
    fp = Path(fmu)
    desc = check_fmu(fp)
    check_limits(paths, desc.variables)  # inside the FMU's declared input range (issue 20)
    try:
        desc.require_cosim()
    except BadFmuError as e:
        raise InputError(f"--fmu {fmu}: {e} (the plant is the Co-Simulation interface)") from None
    if "mpc" in controllers:
        describe_me(fmu)
    try:
        params = check_parameters(fp, params)
    except ValueError as e:
        raise InputError(f"--param: {e}") from None
    results = {}
    with Fmu(fp, description=desc) as f, f.cosim("tvharness-plant") as runner:
        model = f.model_exchange(params) if "mpc" in controllers else None
        try:
            plant = CoSimPlant(runner, params)
            for p in paths:
                cap = identify(runner, params, p.speed, p.limits)
                check_reachable(p, cap)
                runs = [_run_one(c, p, plant, model, cap, mpc_over, pp_over, keep_predictions, progress)
                        for c in controllers]
                results[p.name] = (p, runs, cap)
        finally:
            if model is not None:
                model.close()
    return results


def _run_one(c, p, plant, model, cap, mpc_over, pp_over, keep_predictions, progress):
    """One controller (``"mpc"`` or ``"pp"``) on path ``p``: its closed-loop :class:`~.loop.Run`."""
    if c == "mpc":
        t = mpc_tuning({**p.mpc, **(mpc_over or {})})
        ctrl = Mpc(model, p, cap, t)
    else:
        t = pp_tuning({**p.pure_pursuit, **(pp_over or {})})
        ctrl = PurePursuit(p, cap, t)
    if progress:
        progress(f"{p.name}: {ctrl.label} ...")
    run = run_closed_loop(ctrl, p, plant, cap, t["dt"], p.duration, keep_predictions if c == "mpc" else 0)
    run.tuning = t
    return run
