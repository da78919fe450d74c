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

from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InputError
from ..fmu import BadFmuError, Fmu, check_fmu, describe_me
from ..fmu.variables import check_parameters
from .envelope import check_limits
from .kinematic import KinematicModel
from .loop import run_closed_loop
from .mpc import Mpc, choose_substeps
from .paths import load_path
from .plant import Capability, CoSimPlant, Disturbance, check_reachable, identify, probe
from .purepursuit import PurePursuit
from .tuning import mpc_tuning, pp_tuning


#: controller name -> (kind, prediction model): the MPC on the FMU, the MPC on kinematics, pure pursuit
CONTROLLERS = {"mpc": ("mpc", "fmu"), "mpc_kin": ("mpc", "kinematic"), "pp": ("pp", None)}


@dataclass(frozen=True)
class KinematicSpec:
    """Where ``--controller-model kinematic`` gets its effective track width: ``B_eff`` in m
    (the calibration's ``[baselines]`` B_eff, or a number given), or None: ``"plant"``
    identifies it from the plant at each path's speed (``2 b / yaw_ratio``, with the plant's
    longitudinal slip ``k_u``), ``"unicycle"`` takes the track width ``2 b`` (and ``k_u`` = 1)."""

    B_eff: float | None = None
    source: str = "unicycle"

    def model(self, cap: Capability) -> KinematicModel:
        if self.B_eff is not None:
            return KinematicModel(cap.r_s, self.B_eff, 1.0, self.source)
        if self.source == "plant":
            return KinematicModel(cap.r_s, 2 * cap.b / cap.yaw_ratio, cap.speed_ratio,
                                  f"the plant's steady state at {cap.speed:g} m/s")
        return KinematicModel(cap.r_s, 2 * cap.b, 1.0, "the track width 2 b: unicycle")


def controller_names(controllers, models) -> list:
    """The run names of ``--controllers`` (mpc, pp) and ``--controller-model`` (fmu, kinematic):
    ``mpc`` (MPC on the FMU), ``mpc_kin`` (MPC on kinematics), ``pp``, in that order."""
    out = []
    if "mpc" in controllers:
        out += [{"fmu": "mpc", "kinematic": "mpc_kin"}[m] for m in models]
    return out + (["pp"] if "pp" in controllers else [])


def at_speeds(paths, speeds) -> list:
    """Each path at each speed (named ``name@speed``); the paths themselves without ``speeds``."""
    if not speeds:
        return list(paths)
    return [replace(p, speed=float(v), name=f"{p.name}@{v:g}") for p in paths for v in speeds]


def track(specs, fmu, controllers=("mpc", "pp"), params=None, mpc_over=None, pp_over=None,
          keep_predictions: int = 20, progress=None, models=("fmu",), kinematic: KinematicSpec | None = None,
          disturbance: Disturbance | None = None, speeds=None):
    """Run the controllers on each path (at each of ``speeds``, when given, instead of the
    spec's); ``{name: (TrackPath, [Run], Capability)}``. ``models``: the MPC's prediction
    models (``fmu``: the FMU's Model Exchange derivatives; ``kinematic``: ``kinematic``'s
    B_eff kinematics). InputError (before anything runs) on a bad path spec, FMU or parameter."""
    params = dict(params or {})
    names = controller_names(controllers, models)
    paths = at_speeds(_load_paths(specs), speeds)
    fp = Path(fmu)
    desc = check_fmu(fp)
    check_limits(paths, desc.variables)  # inside the FMU's declared input range (issue 20)
    try:
        desc.require_cosim()
    except BadFmuError as e:
        raise InputError(f"--fmu {fmu}: {e} (the plant is the Co-Simulation interface)") from None
    if "mpc" in names:
        describe_me(fmu)
    has_me = desc.md.modelExchange is not None
    try:
        params = check_parameters(fp, params)
    except ValueError as e:
        raise InputError(f"--param: {e}") from None
    ctx = {"mpc_over": mpc_over, "pp_over": pp_over, "keep_predictions": keep_predictions, "progress": progress,
           "kinematic": kinematic or KinematicSpec(), "disturbance": disturbance, "probes": {}}
    results = {}
    caps = {}
    with Fmu(fp, description=desc) as f, f.cosim("tvharness-plant") as runner:
        # the MPC's model, and the probe's of both MPCs' rollout (docs/track.md)
        want_me = "mpc" in names or (has_me and "mpc_kin" in names)
        model = f.model_exchange(params) if want_me else None
        try:
            plant = CoSimPlant(runner, params)
            for p in paths:
                key = (p.speed, tuple(sorted(p.limits.items())))
                if key not in caps:
                    caps[key] = identify(runner, params, p.speed, p.limits)
                cap = caps[key]
                check_reachable(p, cap)
                results[p.name] = (p, [_run_one(c, p, plant, model, cap, ctx) for c in names], cap)
        finally:
            if model is not None:
                model.close()
    return results


def _load_paths(specs) -> list:
    paths, names = [], set()
    for s in specs:
        p = load_path(s)
        if p.name in names:
            raise InputError(f"{s}: a second path named '{p.name}' (give one a 'name')")
        names.add(p.name)
        paths.append(p)
    return paths


def _auto_substeps(model, p, plant, cap, dt, cache):
    """``substeps`` auto: the rollout whose one-period predictions of this plant come true best
    on the probe manoeuvre (:func:`.plant.probe`, :func:`.mpc.choose_substeps`), scored with
    ``model`` (the FMU's when it has Model Exchange: both MPCs then use the same rollout);
    ``(substeps, {candidate: score})``, cached per capability, period and limits."""
    key = (cap, dt, tuple(sorted(p.limits.items())), id(model))
    if key not in cache:
        Y, W = probe(plant, cap, p.limits, dt)
        best, scores = choose_substeps(model, Y, W, dt)
        cache[key] = best, {str(k): round(v, 4) for k, v in scores.items()}
    return cache[key]


def _run_one(c, p, plant, model, cap, ctx):
    """One controller (a :data:`CONTROLLERS` name) on path ``p``: its closed-loop :class:`~.loop.Run`."""
    kind, pred = CONTROLLERS[c]
    if kind == "mpc":
        t = mpc_tuning({**p.mpc, **(ctx["mpc_over"] or {})})
        m = model if pred == "fmu" else ctx["kinematic"].model(cap)
        if t["substeps"] is None:
            t["substeps"], t["substeps_probe"] = _auto_substeps(model if model is not None else m, p, plant, cap,
                                                                t["dt"], ctx["probes"])
        t["rollout"] = "linearised" if not t["substeps"] else f"nonlinear, {t['substeps']} ROS2 steps per period"
        if pred == "fmu":
            ctrl = Mpc(m, p, cap, t)
        else:
            ctrl = Mpc(m, p, cap, t, name=c, label="LTV MPC, kinematic (OSQP)")
            t["kinematic"], t["B_eff"] = m.describe(), m.B_eff
    else:
        t = pp_tuning({**p.pure_pursuit, **(ctx["pp_over"] or {})})
        ctrl = PurePursuit(p, cap, t)
    if ctx["progress"]:
        ctx["progress"](f"{p.name}: {ctrl.label} ...")
    run = run_closed_loop(ctrl, p, plant, cap, t["dt"], p.duration,
                          ctx["keep_predictions"] if kind == "mpc" else 0, ctx["disturbance"])
    run.tuning = t
    return run
