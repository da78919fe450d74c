"""Linearisation of the FMU at an operating point (``tvharness linearize``).

The FMU's Model Exchange instance (:class:`tvharness.fmu.MeModel`: derivatives and
their exact Jacobians from ``fmi2GetDirectionalDerivative``) gives the right-hand side.
:func:`linearize` gives a :class:`Linearization` (``A, B, C, D`` and ``f``) at an
operating point; :meth:`Linearization.discretize` the zero-order-hold ``A_d, B_d``
over a sample time (the matrix exponential of the augmented matrix
``[[A, B], [0, 0]] * dt``, :func:`expm`, which also takes a stack of matrices).
:func:`steady_state` runs the Co-Simulation side (:class:`tvharness.fmu.FmuRunner`)
at constant inputs until the velocities settle and returns the states there;
:func:`operating_point` resolves states and inputs given by name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import FmuError, InputError
from .fmu import Fmu, FmuRunner, MeModel, Plan, describe_me  # noqa: F401 (MeModel, describe_me: the API)

#: names of docs/model.md's state symbols -> the FMU variable of that state (``--at u=0.1``)
STATE_ALIASES = {"u": "vx", "v": "vy", "r": "yaw_rate"}
#: the largest magnitude of a state or input at an operating point (SI units: m, rad, m/s,
#: rad/s): beyond it a small tracked vehicle is not anywhere (and cos, sin of the heading
#: have no digits left)
MAX_POINT = 1e6
#: the longest --settle (s) and --dt (s): the vehicle's time constants are below a second
MAX_SETTLE = 3600.0
MAX_DT = 3600.0


# ---------------------------------------------------------------------------
# Matrix exponential (stacked) and zero-order hold
# ---------------------------------------------------------------------------

# Pade [13/13] coefficients and the 1-norm bound below which it is used unscaled
# (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm(M) -> np.ndarray:
    """The matrix exponential of a square matrix or of a stack ``(..., n, n)`` of them.

    Scaling and squaring with the [13/13] Pade approximant (one number of squarings for
    the whole stack: the largest one needs), vectorised over the stack. scipy's
    ``expm`` is ~0.5 ms per 9x9 matrix of norm ~300 (the traction's stiff mode over
    0.1 s); this is ~20x faster on a stack of 20 (measured in docs/track.md); checked
    against scipy in ``harness/tests/test_linearize.py``.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[-1]
    norm = np.abs(M).sum(axis=-2).max() if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    A = M / (2.0 ** s)
    b = _PADE13
    I = np.broadcast_to(np.eye(n), A.shape)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * I)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * I
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


def zoh(A, B, dt: float, f=None):
    """Zero-order-hold discretisation over ``dt``: ``(A_d, B_d)`` or, with the drift ``f``
    (the state derivative at the linearisation point), ``(A_d, B_d, g_d)`` where
    ``x(dt) - x0 = (A_d - I) dx0 + B_d du + g_d`` for ``dx_dot = f + A dx + B du``.
    ``A`` may be a stack ``(n, nx, nx)`` (``B``, ``f`` stacked alike)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample time must be a finite number > 0, got {dt!r}")
    nx, nu = A.shape[-1], B.shape[-1]
    na = nu + (0 if f is None else 1)
    M = np.zeros(A.shape[:-2] + (nx + na, nx + na))
    M[..., :nx, :nx] = A
    M[..., :nx, nx:nx + nu] = B
    if f is not None:
        M[..., :nx, nx + nu] = np.asarray(f, float)
    E = expm(M * dt)
    Ad, Bd = E[..., :nx, :nx], E[..., :nx, nx:nx + nu]
    if f is None:
        return Ad, Bd
    return Ad, Bd, E[..., :nx, nx + nu]


# ---------------------------------------------------------------------------
# Operating points
# ---------------------------------------------------------------------------

@dataclass
class Linearization:
    """The continuous linear model at ``(x, u)``: ``dx_dot = A dx + B du``,
    ``dy = C dx + D du`` (``f`` = x_dot and ``y`` the outputs at the point)."""

    state_names: list
    input_names: list
    output_names: list
    x: np.ndarray
    u: np.ndarray
    f: np.ndarray
    y: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    how: str = ""
    params: dict = field(default_factory=dict)
    #: what :func:`smoothness` found: the entries of A, B that describe a non-smooth point
    warnings: list = field(default_factory=list)

    def discretize(self, dt: float):
        """``(A_d, B_d)``: zero-order hold over ``dt`` (:func:`zoh`)."""
        return zoh(self.A, self.B, dt)

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def linearize(model: MeModel, x, u, how: str = "") -> Linearization:
    """The :class:`Linearization` of ``model`` at states ``x`` and inputs ``u``, with the
    warnings of :func:`smoothness` for that point."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    point = ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(list(model.state_names) + list(model.input_names),
                                                         np.concatenate([x, u])))
    try:
        f, A, B, C, D = model.jacobians(x, u, outputs=True)
        xs = model.states()
        y = model.outputs(xs, u, update_modes=False)
        lin = Linearization(model.state_names, model.input_names, model.output_names, xs, u,
                            f, y, A, B, C, D, how, dict(model.params))
        lin.warnings = smoothness(model, xs, u, A, B)
        model.set_point(xs, u)  # the point itself again, its modes chosen there
    except FmuError as e:
        raise InputError(f"the FMU cannot be linearised at {point}: {e}") from None
    bad = [name for name, M in (("x_dot", f), ("A", A), ("B", B), ("C", C), ("D", D), ("y", y))
           if not np.all(np.isfinite(M))]
    if bad:
        raise InputError(f"the FMU cannot be linearised at {point}: {', '.join(bad)} not finite there")
    return lin


#: the one-sided steps of :func:`smoothness`, relative to max(1, |value|) (m/s, rad/s, rad, m):
#: the larger shows a slope the point does not have, the smaller tells a kink (a jump of the
#: slope that stays as the step shrinks) from curvature (a difference that shrinks with it)
SMOOTHNESS_STEPS = (1e-4, 1e-6)
#: an entry is "0" below this share of its row's largest slope, a slope "differs" beyond it
SMOOTHNESS_TOL = 1e-3


def _quotients(model: MeModel, z, f0, step: float) -> np.ndarray:
    """One-sided difference quotients of ``f`` at ``z`` (states then inputs), modes frozen:
    ``Q[0]`` right, ``Q[1]`` left, each ``(nx, nx + nu)``."""
    Q = np.empty((2, model.nx, len(z)))
    for j in range(len(z)):
        h = step * max(1.0, abs(z[j]))
        for k, sgn in enumerate((1.0, -1.0)):
            zz = z.copy()
            zz[j] += sgn * h
            fz = model.derivatives(zz[:model.nx], zz[model.nx:], update_modes=False)
            Q[k, :, j] = sgn * (fz - f0) / h
    return Q


def smoothness(model: MeModel, x, u, A, B) -> list[str]:
    """Where the exact Jacobians at ``(x, u)`` describe a non-smooth point: for each state and
    input, the one-sided difference quotients of ``f`` (modes frozen at the point, steps
    :data:`SMOOTHNESS_STEPS`) against the entry of ``A`` or ``B``. Two findings, each a
    sentence naming the entry, its value and the slopes beside it: a **zero slope** the
    function does not have a step away (law 1 at vy = 0 while the vehicle turns: the lateral
    force grows like vy |vy|, so d(vy_dot)/d(vy) = 0 and the eigenvalues from it describe
    no real behaviour), and a **kink** (left and right slopes that differ however small the
    step: law 0's Coulomb friction where the vehicle sticks laterally)."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    z = np.concatenate([x, u])
    J = np.hstack([A, B])
    names = list(model.state_names) + list(model.input_names)
    model.set_point(x, u)
    f0 = model.derivatives(x, u, update_modes=False)
    big, small = (_quotients(model, z, f0, h) for h in SMOOTHNESS_STEPS)
    out = []
    for i in range(J.shape[0]):
        scale = max(np.abs(J[i]).max(initial=0.0), np.abs(big[:, i]).max(initial=0.0))
        if scale == 0:
            continue
        tol = SMOOTHNESS_TOL * scale
        for j in range(J.shape[1]):
            what = f"d({model.state_names[i]}_dot)/d({names[j]})"
            at = f"{names[j]} = {_fmt(z[j])}"
            (right, left), exact = big[:, i, j], J[i, j]
            jump, jump_big = abs(small[0, i, j] - small[1, i, j]), abs(right - left)
            if abs(exact) <= 1e-9 * scale and max(abs(right), abs(left)) > tol:
                h = SMOOTHNESS_STEPS[0] * max(1.0, abs(z[j]))
                out.append(f"{what} is 0 at {at}, but {_fmt(left)} (left) and {_fmt(right)} (right) "
                           f"{h:.0e} away: a zero slope at a non-smooth point (with lateral law 1 at "
                           "vy = 0 the lateral force grows like vy |vy|); the eigenvalues it gives describe no "
                           "real behaviour: linearise where the vehicle slides laterally (e.g. --steady)")
            elif jump > max(tol, 0.05 * np.abs(small[:, i, j]).max()) and jump > 0.5 * jump_big:
                out.append(f"{what} at {at}: a kink, the slope is {_fmt(small[1, i, j])} on the left and "
                           f"{_fmt(small[0, i, j])} on the right (the Jacobian says {_fmt(exact)}): the linear "
                           "model holds on one side only")
    return out


def envelope_warnings(variables: dict, lin: Linearization) -> list[str]:
    """A sentence for each input of the point outside its declared min/max (the model's
    validated envelope; the FMU accepts it)."""
    out = []
    for n, v in zip(lin.input_names, lin.u):
        var = variables.get(n)
        if var is not None and ((var.min is not None and v < var.min) or (var.max is not None and v > var.max)):
            out.append(f"the input {n} = {_fmt(v)} is outside its declared range {var.range_text()}: the model is "
                       "validated inside it")
    return out


def check_discretization(lin: Linearization, dt: float) -> None:
    """``A_d, B_d`` over ``dt`` are finite (an InputError naming ``dt`` otherwise)."""
    Ad, Bd = lin.discretize(dt)
    if not (np.all(np.isfinite(Ad)) and np.all(np.isfinite(Bd))):
        raise InputError(f"--dt {dt:g}: A_d, B_d overflow over this sample time (not finite); give a shorter one")


def state_output(name: str) -> str:
    """The Co-Simulation output that carries state ``name`` (the same variable, or the
    docs/model.md symbol's variable: u -> vx, v -> vy, r -> yaw_rate)."""
    return STATE_ALIASES.get(name, name)


def steady_state(fmu, omega_L: float, omega_R: float, params=None, settle: float = 30.0,
                 state_names=("X", "Y", "psi", "vx", "vy", "yaw_rate"), progress=None) -> dict:
    """The states after ``settle`` seconds at constant inputs from the FMU's initial state
    (the Co-Simulation side; ``fmu``: a :class:`tvharness.fmu.Fmu` or the FMU file's path):
    ``{state: value}``. The run is steps that double (from 10 ms), so that a slow parameter
    set shows its ``progress(t, t0, t1)`` (see :meth:`tvharness.fmu.FmuRunner.run`)."""
    if not (math.isfinite(settle) and 0 < settle <= MAX_SETTLE):
        raise InputError(f"--settle {settle:g}: must be a number of seconds in (0, {MAX_SETTLE:g}]")
    outs = [state_output(s) for s in state_names]
    with (fmu.cosim() if isinstance(fmu, Fmu) else FmuRunner(fmu)) as r:
        missing = [o for o in outs if o not in r.outputs]
        if missing:
            raise InputError(f"--fmu {r.fmu_path}: the Co-Simulation side has no output {', '.join(missing)} "
                             "for the states")
        n = max(1, round(settle / 0.01))
        try:
            vals = r.final(Plan.doubling(omega_L, omega_R, n, settle / n), params=params, outputs=outs, merge=False,
                           progress=progress)
        except FmuError as e:
            raise InputError(f"--steady omega_L = {omega_L:g}, omega_R = {omega_R:g} over {settle:g} s: the FMU "
                             f"did not settle there: {e}") from None
    return {s: vals[o] for s, o in zip(state_names, outs)}


# ---------------------------------------------------------------------------
# Operating points by name
# ---------------------------------------------------------------------------

def operating_point(model: MeModel, at: dict, base: dict):
    """``(x, u)``: states and inputs from ``base`` (defaults) overridden by ``at``, by name
    (the FMU's state and input names, or docs/model.md's u, v, r). A state given twice in
    ``at`` (``u`` and ``vx``) with two values, or a value beyond :data:`MAX_POINT`, is an
    InputError."""
    names = {n: ("x", i) for i, n in enumerate(model.state_names)}
    names.update({n: ("u", i) for i, n in enumerate(model.input_names)})
    for alias, target in STATE_ALIASES.items():
        if alias not in names and target in names:
            names[alias] = names[target]
            if alias in at and target in at and at[alias] != at[target]:
                raise InputError(f"--at: {alias} = {at[alias]:g} and {target} = {at[target]:g} name the same state "
                                 f"({alias} is docs/model.md's symbol of {target}) with two values: give one")
    for k, v in at.items():
        if k in names and not abs(v) <= MAX_POINT:
            raise InputError(f"--at: {k} = {v:g} is beyond any operating point of the vehicle (|value| <= "
                             f"{MAX_POINT:g} in SI units: m, rad, m/s, rad/s)")
    x = np.zeros(model.nx)
    u = np.zeros(model.nu)
    for src in (base, at):
        for k, v in src.items():
            if k not in names:
                known = ", ".join(list(model.state_names) + list(model.input_names))
                al = ", ".join(f"{a} = {t}" for a, t in STATE_ALIASES.items() if t in model.state_names)
                raise InputError(f"--at: '{k}' is not a state or an input of the FMU (states and inputs: "
                                 f"{known}; aliases {al}; parameters go in --param)")
            kind, i = names[k]
            (x if kind == "x" else u)[i] = v
    return x, u


def _fmt(v: float) -> str:
    return f"{v + 0.0:.6g}"


def _matrix_md(M, rows, cols) -> str:
    lines = ["| | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for r, row in zip(rows, M):
        lines.append(f"| {r} | " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines)


def eigen_table(lin: Linearization, dt: float):
    """Rows ``(i, continuous eigenvalue, time constant or period, discrete eigenvalue, |z|)``."""
    Ad, _ = lin.discretize(dt)
    lc = lin.eigenvalues()
    order = np.argsort(lc.real)
    rows = []
    for i in order:
        lam = lc[i]
        z = np.exp(lam * dt)  # the eigenvalues of A_d are exp(lambda dt)
        tau = (f"{-1.0 / lam.real:.4g} s" if lam.real < 0 else ("integrator" if lam.real == 0 else
               f"unstable, doubling {math.log(2) / lam.real:.4g} s"))
        rows.append((lam, tau, z))
    return rows, np.linalg.eigvals(Ad)


def report_text(lin: Linearization, dt: float) -> str:
    Ad, Bd = lin.discretize(dt)
    rows, zd = eigen_table(lin, dt)
    lines = [f"# Linearisation of {lin.how}", "",
             "Operating point: " + ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(lin.state_names, lin.x)) + "; "
             + ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(lin.input_names, lin.u)),
             "Parameters set: " + (", ".join(f"{k} = {v}" for k, v in lin.params.items()) or "none (start values)"),
             "x_dot at the point: " + ", ".join(f"{_fmt(v)}" for v in lin.f)
             + (" (not an equilibrium: the linear model is about a moving point)" if np.abs(lin.f[3:]).max(initial=0) > 1e-6 else ""),
             ""]
    if lin.warnings:
        lines += ["## Warnings: a non-smooth point", ""] + [f"- {w}" for w in lin.warnings] + [""]
    lines += [f"## Eigenvalues (continuous; discrete over dt = {dt:g} s, zero-order hold)", "",
             "| # | lambda (1/s) | time constant | z = exp(lambda dt) | abs(z) |", "|---|---|---|---|---|"]
    for i, (lam, tau, z) in enumerate(rows):
        lines.append(f"| {i + 1} | {_c(lam)} | {tau} | {_c(z)} | {abs(z):.6g} |")
    lines.append("")
    lines.append(f"Eigenvalues of A_d computed directly: {', '.join(_c(z) for z in sorted(zd, key=lambda z: abs(z)))}")
    sx, su, sy = lin.state_names, lin.input_names, lin.output_names
    for title, M, r, c in (("A = df/dx", lin.A, sx, sx), ("B = df/du", lin.B, sx, su),
                           ("C = dy/dx", lin.C, sy, sx), ("D = dy/du", lin.D, sy, su),
                           (f"A_d (dt = {dt:g} s)", Ad, sx, sx), (f"B_d (dt = {dt:g} s)", Bd, sx, su)):
        lines += ["", f"## {title}", "", _matrix_md(M, r, c)]
    return "\n".join(lines) + "\n"


def _c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return _fmt(z.real)
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}j"


def plot_eigenvalues(path, lin: Linearization, dt: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lc = lin.eigenvalues()
    Ad, _ = lin.discretize(dt)
    zd = np.linalg.eigvals(Ad)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.4))
    re = lc.real
    # symmetric log scale: the stiff traction mode is ~1000x the slow ones
    a1.scatter(re, lc.imag, marker="x", color="tab:red", zorder=3)
    a1.set_xscale("symlog", linthresh=1e-2)
    a1.axvline(0, color="k", lw=0.8)
    a1.axhline(0, color="k", lw=0.8)
    a1.set_xlabel("Re lambda [1/s] (symlog)")
    a1.set_ylabel("Im lambda [1/s]")
    a1.set_title("continuous: eig(A)")
    a1.grid(True, alpha=0.3)
    th = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
    a2.scatter(zd.real, zd.imag, marker="o", facecolors="none", edgecolors="tab:blue", zorder=3)
    a2.set_aspect("equal")
    a2.set_xlim(-1.15, 1.15)
    a2.set_ylim(-1.15, 1.15)
    a2.set_xlabel("Re z")
    a2.set_ylabel("Im z")
    a2.set_title(f"discrete (ZOH, dt = {dt:g} s): eig(A_d)")
    a2.grid(True, alpha=0.3)
    fig.suptitle(lin.how, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def to_json(lin: Linearization, dt: float) -> dict:
    Ad, Bd = lin.discretize(dt)
    ev = lin.eigenvalues()
    zd = np.linalg.eigvals(Ad)
    cpl = lambda a: [[float(z.real), float(z.imag)] for z in a]  # noqa: E731
    return {"format": "tvharness-linearization/1", "how": lin.how, "params": lin.params,
            "states": lin.state_names, "inputs": lin.input_names, "outputs": lin.output_names,
            "x": lin.x.tolist(), "u": lin.u.tolist(), "x_dot": lin.f.tolist(), "y": lin.y.tolist(),
            "A": lin.A.tolist(), "B": lin.B.tolist(), "C": lin.C.tolist(), "D": lin.D.tolist(),
            "dt": dt, "A_d": Ad.tolist(), "B_d": Bd.tolist(),
            "eigenvalues": cpl(ev), "eigenvalues_discrete": cpl(zd), "warnings": list(lin.warnings)}
