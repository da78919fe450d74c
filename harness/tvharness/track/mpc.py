"""Linear time-varying MPC for path tracking (a QP per control period, solved by OSQP).

Every period ``dt``, from the measured state ``x0``:

1. *Reference.* The vehicle's progress ``s0`` on the path (:class:`tvharness.paths.Projector`);
   reference points at ``s0 + v dt k`` (k = 1..N, ``v`` the path speed): position,
   heading, forward speed ``v``, yaw rate ``v kappa``; the feed-forward inputs of the
   curvature through the plant's identified steady-state gains (:class:`.plant.Capability`).
2. *Nominal trajectory.* The previous period's plan shifted by one (the first period:
   the feed-forward inputs), rolled out from ``x0`` through the prediction model's
   nonlinear right-hand side (``substeps`` ROS2 steps per period; the model: the FMU's
   Model Exchange derivatives, :class:`tvharness.fmu.MeModel`, or the kinematic model of
   :mod:`.kinematic`).
3. *Linearisation along it.* At each nominal point (x_k, w_k), k = 0..N-1, the model's
   exact Jacobians ``A_k, B_k`` (the FMU's directional derivatives), discretised by
   zero-order hold (:func:`tvharness.linearize.zoh`), with the offset that keeps the
   nominal trajectory exact: ``x_{k+1} = Ad_k x_k + Bd_k w_k + c_k``. (``substeps = 0``:
   the earlier scheme, linearised at (x_k, w_{k-1}) and rolled out through the linear
   model, :meth:`Mpc._linear_rollout`.)
4. *QP.* Decision variables ``x_1..x_N, w_0..w_{N-1}``; cost: lateral and along-path
   position error to the reference (weights in the path's frame at each point),
   heading, speed and yaw-rate errors, inputs to the feed-forward, input changes
   (``w_{-1}`` the input applied last); the last stage's state weights times
   ``terminal``. Constraints: the dynamics, input bounds, rate limits
   ``|w_k - w_{k-1}| <= rate_max dt``, and optionally a corridor ``|lateral error| <=
   corridor`` on the predicted positions (hard). The sparsity is fixed; every period
   only values change (``OSQP.update``), warm-started from the shifted solution.
   A sequential QP: while the solution moves more than ``sqp_tol`` from the nominal inputs,
   the nominal becomes the solution and steps 2-4 run again (up to ``sqp_iterations``).
5. *Apply* ``w_0``. With ``delay`` = d > 0 (a known input latency of d periods), the plan
   starts from the measured state carried forward through the d inputs sent but not yet
   acting (:meth:`Mpc._ahead`). A QP that OSQP does not solve (primal infeasible, iteration limit,
   ...) is recorded for that period with its status and the controller falls back
   visibly: the previous plan's next input (or the last input, held), within the
   bounds and rate limits.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..linearize import state_output, zoh
from .paths import Projector
from .plant import STATE_OUTPUTS

#: OSQP statuses whose solution is applied
SOLVED = ("solved", "solved inaccurate")
#: ROS2's gamma (1 + 1/sqrt(2): L-stable)
ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
#: the rollouts ``substeps = None`` (auto) chooses from: the linearised one and 8 ROS2 steps per
#: period (4 predicted the Husky's yaw rate half as well and left its MPC on the FMU sensitive:
#: docs/track.md)
AUTO_SUBSTEPS = (0, 8)


def ros2_period(der, Wi, x, w, h: float, m: int):
    """``m`` steps of ROS2 (W-method form, ``Wi`` = (I - gamma h A)^-1) of ``x_dot = der(x, w)``
    at the held input ``w``: ``(x after m h, wall time in der)``."""
    t = 0.0
    for _ in range(m):
        c0 = time.perf_counter()
        k1 = Wi @ der(x, w)
        f2 = der(x + h * k1, w)
        t += time.perf_counter() - c0
        x = x + h * (1.5 * k1 + 0.5 * (Wi @ (f2 - 2.0 * k1)))
    return x, t


def one_step(model, x, w_prev, w, dt: float, substeps: int):
    """The state one period after ``x`` at the input ``w`` (the plant held ``w_prev`` before)
    as the MPC's nominal rollout predicts it: linearised at (x, w_prev) for ``substeps = 0``,
    else ``substeps`` ROS2 steps with that point's Jacobian (:meth:`Mpc._rollout`)."""
    f, A, B, _, _ = model.jacobians(x, w_prev, outputs=False)
    if not substeps:
        _, Bd, g = zoh(A, B, dt, f)
        return x + g + Bd @ (np.asarray(w, float) - w_prev)
    h = dt / substeps
    Wi = np.linalg.inv(np.eye(len(x)) - ROS2_GAMMA * h * A)
    return ros2_period(model.derivatives, Wi, np.asarray(x, float), w, h, substeps)[0]


def state_scale(names) -> np.ndarray:
    """The MPC's state scales of "moved" (and of the rollout probe's error) for the state ``names``."""
    sc = {"X": 1e-3, "Y": 1e-3, "psi": 1e-2, "vx": 5e-3, "vy": 5e-3, "yaw_rate": 2e-2}
    return np.array([sc[state_output(n)] for n in names])


def choose_substeps(model, Y, W, dt: float, candidates=AUTO_SUBSTEPS):
    """The rollout (a ``substeps`` value of ``candidates``) whose one-period predictions come
    closest to the plant's on a probe manoeuvre: ``Y`` (n + 1, 6) the plant's states
    (:data:`STATE_OUTPUTS` order) under the inputs ``W`` (n + 1, 2), ``W[0]`` held before the
    first period. The error of one prediction is its largest state error in units of
    :func:`state_scale`; the score is the RMS over the probe. ``(best, {candidate: score})``;
    a tie (within 1 %) goes to the first candidate (the cheaper)."""
    names = [state_output(n) for n in model.state_names]
    perm = np.array([STATE_OUTPUTS.index(n) for n in names])
    sc = state_scale(model.state_names)
    X = np.asarray(Y, float)[:, perm]
    scores = {}
    for m in candidates:
        e = [np.max(np.abs(one_step(model, X[k], W[k], W[k + 1], dt, m) - X[k + 1]) / sc)
             for k in range(len(X) - 1)]
        scores[m] = float(np.sqrt(np.mean(np.square(e))))
    best = candidates[0]
    for m in candidates[1:]:
        if scores[m] < 0.99 * scores[best]:
            best = m
    return best, scores


class Mpc:
    name = "mpc"
    label = "LTV MPC (OSQP)"

    def __init__(self, model, path, cap, tuning: dict, name: str | None = None, label: str | None = None):
        import osqp

        self.name = name or self.name
        self.label = label or self.label
        self.model, self.path, self.cap, self.t = model, path, cap, tuning
        self.dt = float(tuning["dt"])
        self.N = N = int(tuning["horizon"])
        nx, nu = model.nx, model.nu
        if nu != 2:
            raise ValueError(f"the model has {nu} inputs; the tracker drives two (omega_L, omega_R)")
        self.nx, self.nu = nx, nu
        # model state index of each plant state output, and back
        names = [state_output(n) for n in model.state_names]
        missing = [o for o in STATE_OUTPUTS if o not in names]
        if missing:
            raise ValueError(f"the model's states {model.state_names} do not include {missing}")
        self.perm = np.array([STATE_OUTPUTS.index(n) for n in names])  # model x = plant y[perm]
        self.iX, self.iY, self.ipsi, self.iu, self.iv, self.ir = (names.index(o) for o in STATE_OUTPUTS)
        lim = path.limits
        self.lo, self.hi = lim["omega_min"], lim["omega_max"]
        self.dw = lim["rate_max"] * self.dt
        self.corridor = float(tuning["corridor"])
        self.trust = float(tuning["trust"])
        self.sqp = int(tuning["sqp_iterations"])
        self.sqp_tol = float(tuning["sqp_tol"])
        # None ("auto"): track() resolves it by choose_substeps on the plant; built directly, linearised
        self.substeps = int(tuning["substeps"] or 0)
        self.delay = int(tuning.get("delay", 0))
        # the states' scales of "moved" (another SQP iteration beyond one of them)
        self.scale = state_scale(model.state_names)
        self._build()
        self.prob = osqp.OSQP()
        self.prob.setup(self.P, np.zeros(self.n), self.A, self.l, self.u, verbose=False,
                        eps_abs=tuning["eps"], eps_rel=tuning["eps"], max_iter=int(tuning["max_iter"]),
                        polishing=False, warm_starting=True, check_termination=10,
                        eps_prim_inf=1e-6, eps_dual_inf=1e-6)
        self.reset(None, None)

    # -- structure -------------------------------------------------------------
    def _build(self):
        import scipy.sparse as sp

        N, nx, nu = self.N, self.nx, self.nu
        n = N * (nx + nu)
        self.n = n
        xi = lambda k: (k - 1) * nx  # noqa: E731 - x_k, k = 1..N
        wi = lambda k: N * nx + k * nu  # noqa: E731 - w_k, k = 0..N-1
        self._xi, self._wi = xi, wi
        rows, cols = [], []
        # (1) dynamics rows k*nx..: x_{k+1} - Ad_k x_k - Bd_k w_k = c_k
        g_I = (np.repeat(np.arange(N), nx) * nx + np.tile(np.arange(nx), N),
               np.array([xi(k + 1) + i for k in range(N) for i in range(nx)]))
        g_A = ([k * nx + i for k in range(1, N) for i in range(nx) for j in range(nx)],
               [xi(k) + j for k in range(1, N) for i in range(nx) for j in range(nx)])
        g_B = ([k * nx + i for k in range(N) for i in range(nx) for j in range(nu)],
               [wi(k) + j for k in range(N) for i in range(nx) for j in range(nu)])
        m = N * nx
        # (2) input bounds (w_0 row also carries the rate limit from w_{-1})
        g_U = (m + np.arange(N * nu), wi(0) + np.arange(N * nu))
        m += N * nu
        # (3) rates k = 1..N-1: w_k - w_{k-1}
        r3 = [m + (k - 1) * nu + j for k in range(1, N) for j in range(nu)]
        g_R = (r3 + r3, [wi(k) + j for k in range(1, N) for j in range(nu)]
               + [wi(k - 1) + j for k in range(1, N) for j in range(nu)])
        m += (N - 1) * nu
        groups = [g_I, g_A, g_B, g_U, g_R]
        # (4) corridor: n_k . p_k, k = 1..N
        if self.corridor > 0:
            g_C = ([m + k - 1 for k in range(1, N + 1) for _ in (0, 1)],
                   [xi(k) + c for k in range(1, N + 1) for c in (self.iX, self.iY)])
            groups.append(g_C)
            m += N
        self.m = m
        self._groups = [len(g[0]) for g in groups]
        rr = np.concatenate([np.asarray(g[0]) for g in groups])
        cc = np.concatenate([np.asarray(g[1]) for g in groups])
        A = sp.csc_matrix((np.arange(1, len(rr) + 1, dtype=float), (rr, cc)), shape=(m, n))
        self._perm_A = A.data.astype(int) - 1
        self._const_A = np.concatenate([np.ones(len(g_I[0])), np.zeros(len(g_A[0]) + len(g_B[0])),
                                        np.ones(len(g_U[0])), np.r_[np.ones(len(r3)), -np.ones(len(r3))]])
        self._build_cost(A)

    def _build_cost(self, A):
        """The cost's fixed sparsity (and the constraints' initial values, ``A``'s pattern)."""
        import scipy.sparse as sp

        N, nx, nu, n, m = self.N, self.nx, self.nu, self.n, self.m
        xi, wi = self._xi, self._wi
        # P (upper triangle): per stage k the (X, Y) block and the other state diagonals;
        # inputs: diagonal and the rate coupling w_k[j] - w_{k+1}[j]
        pr, pc = [], []
        iX, iY = sorted((self.iX, self.iY))
        others = [i for i in range(nx) if i not in (self.iX, self.iY)]
        for k in range(1, N + 1):
            b = xi(k)
            pr += [b + iX, b + iX, b + iY]
            pc += [b + iX, b + iY, b + iY]
        for k in range(1, N + 1):
            for i in others:
                pr.append(xi(k) + i)
                pc.append(xi(k) + i)
        for k in range(N):
            for j in range(nu):
                pr.append(wi(k) + j)
                pc.append(wi(k) + j)
        for k in range(N - 1):
            for j in range(nu):
                pr.append(wi(k) + j)
                pc.append(wi(k + 1) + j)
        self._others = others
        P = sp.csc_matrix((np.arange(1, len(pr) + 1, dtype=float), (pr, pc)), shape=(n, n))
        self._perm_P = P.data.astype(int) - 1
        self._np = len(pr)
        t = self.t
        self._w_state = {self.ipsi: t["q_heading"], self.iu: t["q_speed"], self.iv: t["q_lateral_speed"],
                         self.ir: t["q_yaw_rate"]}
        stage = np.ones(N)
        stage[-1] = t["terminal"]
        self._stage = stage
        diag_w = np.full((N, nu), t["r_input"] + 2 * t["r_rate"])
        diag_w[-1] = t["r_input"] + t["r_rate"]
        self._P_w = np.concatenate([2 * diag_w.ravel(), np.full((N - 1) * nu, -2 * t["r_rate"])])
        self._P_o = np.concatenate([2 * stage[:, None] * np.array([self._w_state.get(i, 0.0) for i in others])]).ravel()
        # initial values (convex, consistent); every period replaces them
        a_init = np.concatenate([self._const_A, np.zeros(2 * N if self.corridor > 0 else 0)])
        self.A = sp.csc_matrix((a_init[self._perm_A], A.indices, A.indptr), shape=(m, n))
        p_init = np.concatenate([np.tile([1.0, 0.0, 1.0], N), self._P_o, self._P_w])
        self.P = sp.csc_matrix((p_init[self._perm_P], P.indices, P.indptr), shape=(n, n))
        self.l = np.full(m, -np.inf)
        self.u = np.full(m, np.inf)
        self.l[:N * nx] = self.u[:N * nx] = 0.0
        self.pred = None

    # -- run -------------------------------------------------------------------
    def reset(self, x0, w_prev):
        self.proj = Projector(self.path)
        self.Ubar = None
        self.Xguess = None
        self.z = None
        self.w_prev = None if w_prev is None else np.asarray(w_prev, float)
        # delay compensation: the inputs sent but not yet acting (oldest first), the one acting now
        self.held = self.w_prev
        self.pending = [] if w_prev is None else [self.w_prev.copy() for _ in range(self.delay)]

    def _ahead(self, x0):
        """``delay`` > 0: the measured state carried forward through the inputs already sent and
        not yet acting (the model's own one-period predictions, :func:`one_step`): the state
        at which this period's input will begin to act."""
        x, prev = x0, self.held
        for w in self.pending:
            x = one_step(self.model, x, prev, w, self.dt, self.substeps)
            prev = w
        return x

    def _linearize(self, x0, w_prev, Ubar, Xguess=None):
        """The QP's model ``x_{k+1} = Ad_k x_k + Bd_k w_k + c_k`` along the nominal trajectory:
        ``(Xlin, Ad, Bd, c, t_fmu)``; :meth:`_rollout` when ``substeps`` > 0 (the default),
        else :meth:`_linear_rollout`."""
        if self.substeps:
            return self._rollout(x0, w_prev, Ubar)
        return self._linear_rollout(x0, w_prev, Ubar, Xguess)

    def _rollout(self, x0, w_prev, Ubar):
        """The nominal inputs ``Ubar`` rolled out from ``x0`` through the model's *nonlinear*
        right-hand side: ``substeps`` steps per period of ROS2 (the L-stable second-order
        Rosenbrock method of Verwer et al. 1999, SIAM J. Sci. Comput. 20(4)) as a W-method,
        its matrix the Jacobian ``A_k`` at (x_k, Ubar_{k-1}) (``Ubar_{-1}`` = ``w_prev``, the
        input the plant holds) frozen over the period. The QP's model of step k is the
        linearisation at that same point (x_k, Ubar_{k-1}), where the stiff velocities are near
        their quasi-steady state (the sensitivity of the step to its input change; at
        (x_k, Ubar_k) the saturating traction's slope belongs to a transient, and the SQP
        chattered), discretised by zero-order hold (one batched exponential), its offset
        making the nominal trajectory exact: ``c_k = x_{k+1} - Ad_k x_k - Bd_k Ubar_k``.
        The model's ``jacobians`` is called once per period, ``derivatives`` twice per step."""
        N, nx, dt = self.N, self.nx, self.dt
        h = dt / self.substeps
        Xn = np.empty((N + 1, nx))
        Xn[0] = x0
        A = np.empty((N, nx, nx))
        B = np.empty((N, nx, self.nu))
        eye = np.eye(nx)
        jac, der = self.model.jacobians, self.model.derivatives
        t_fmu = 0.0
        for k in range(N):
            x, w = Xn[k], Ubar[k]
            c0 = time.perf_counter()
            _, A[k], B[k], _, _ = jac(x, w_prev if k == 0 else Ubar[k - 1], outputs=False)
            t_fmu += time.perf_counter() - c0
            x, t = ros2_period(der, np.linalg.inv(eye - ROS2_GAMMA * h * A[k]), x, w, h, self.substeps)
            t_fmu += t
            if not np.all(np.isfinite(x)):
                raise FloatingPointError(f"the prediction model's rollout is not finite at step {k}")
            Xn[k + 1] = x
        Ad, Bd = zoh(A, B, dt)
        c = Xn[1:] - np.einsum("kij,kj->ki", Ad, Xn[:N]) - np.einsum("kij,kj->ki", Bd, Ubar)
        return Xn, Ad, Bd, c, t_fmu

    def _linear_rollout(self, x0, w_prev, Ubar, Xguess=None):
        """``substeps = 0``: the scheme before the nonlinear rollout (kept for comparison,
        docs/track.md). Step k is linearised at (x_k, u_{k-1}), u_{-1} = ``w_prev`` (the input the plant
        holds): the velocities at x_k are near their quasi-steady state for the input before
        it, and the step's input change is a deviation (linearising at an input the
        velocities are far from equilibrium with mispredicts the stiff, saturating
        traction). The nominal states x_k are rolled out from ``x0`` with the nominal inputs
        ``Ubar`` through the linearised model itself (sequential: one zero-order hold per
        step), or, given ``Xguess`` (the last period's converged prediction, shifted: the
        measurement agreed with it), taken from it (all points at once, one batched zero-order
        hold). Linearising at predicted states that are not converged diverged in the
        line-offset transient (the linear predictions of the stiff velocities are poor far
        from the nominal): then the rollout is used."""
        N, nx, nu, dt = self.N, self.nx, self.nu, self.dt
        Ulin = np.vstack([w_prev[None, :], Ubar[:-1]])
        if Xguess is not None:
            Xlin = np.vstack([x0[None, :], Xguess])
            c0 = time.perf_counter()
            F, Ac, Bc = self.model.jacobians_along(Xlin[:N], Ulin)
            t_fmu = time.perf_counter() - c0
            Ad, Bd, g = zoh(Ac, Bc, dt, F)
            c = Xlin[:N] + g - np.einsum("kij,kj->ki", Ad, Xlin[:N]) - np.einsum("kij,kj->ki", Bd, Ulin)
            return Xlin, Ad, Bd, c, t_fmu
        Xlin = np.empty((N + 1, nx))
        Xlin[0] = x0
        Ad = np.empty((N, nx, nx))
        Bd = np.empty((N, nx, nu))
        c = np.empty((N, nx))
        jac = self.model.jacobians
        t_fmu = 0.0
        for k in range(N):
            c0 = time.perf_counter()
            f, A, B, _, _ = jac(Xlin[k], Ulin[k], outputs=False)
            t_fmu += time.perf_counter() - c0
            Ad[k], Bd[k], g = zoh(A, B, dt, f)
            c[k] = Xlin[k] + g - Ad[k] @ Xlin[k] - Bd[k] @ Ulin[k]
            Xlin[k + 1] = Ad[k] @ Xlin[k] + Bd[k] @ Ubar[k] + c[k]
        return Xlin, Ad, Bd, c, t_fmu

    def _update(self, x0, w_prev, Ubar, ref, Ad, Bd, c):
        """Load the QP's values for this model and reference into OSQP."""
        N, nx, nu = self.N, self.nx, self.nu
        xy, th, ka, wff, v = ref
        vals = [self._const_A[:N * nx], -Ad[1:].ravel(), -Bd.ravel(),
                self._const_A[N * nx + (N - 1) * nx * nx + N * nx * nu:]]
        nrm = np.column_stack([-np.sin(th[1:]), np.cos(th[1:])])  # left normal at each reference point
        tan = np.column_stack([np.cos(th[1:]), np.sin(th[1:])])
        if self.corridor > 0:
            vals.append(nrm.ravel())  # columns X, Y of each corridor row
        Ax = np.concatenate(vals)[self._perm_A]
        l, u = self.l, self.u
        beq = c.copy()
        beq[0] += Ad[0] @ x0
        l[:N * nx] = u[:N * nx] = beq.ravel()
        m0 = N * nx
        lo = np.full((N, nu), self.lo)
        hi = np.full((N, nu), self.hi)
        if self.trust > 0:  # the linear model is trusted this far from the nominal inputs
            lo = np.maximum(lo, Ubar - self.trust)
            hi = np.minimum(hi, Ubar + self.trust)
        lo0 = np.maximum(lo[0], w_prev - self.dw)
        hi0 = np.minimum(hi[0], w_prev + self.dw)
        if np.any(lo0 > hi0):  # a nominal far from the held input (first period, fallback)
            lo0 = np.maximum(self.lo, w_prev - self.dw)
            hi0 = np.minimum(self.hi, w_prev + self.dw)
        lo[0], hi[0] = lo0, hi0
        l[m0:m0 + N * nu], u[m0:m0 + N * nu] = lo.ravel(), hi.ravel()
        m1 = m0 + N * nu
        l[m1:m1 + (N - 1) * nu] = -self.dw
        u[m1:m1 + (N - 1) * nu] = self.dw
        m2 = m1 + (N - 1) * nu
        if self.corridor > 0:
            r = np.einsum("ki,ki->k", nrm, xy[1:])
            l[m2:m2 + N] = r - self.corridor
            u[m2:m2 + N] = r + self.corridor
        # cost: position block in the path frame, then the other states, then inputs
        st = self.t
        Qp = (st["q_lateral"] * nrm[:, :, None] * nrm[:, None, :]
              + st["q_longitudinal"] * tan[:, :, None] * tan[:, None, :]) * self._stage[:, None, None]
        iX, iY = self.iX, self.iY
        a, b = (0, 1) if iX < iY else (1, 0)
        Pp = np.column_stack([Qp[:, a, a], Qp[:, a, b], Qp[:, b, b]]) * 2
        Px = np.concatenate([Pp.ravel(), self._P_o, self._P_w])[self._perm_P]
        q = np.zeros(self.n)
        base = np.arange(N) * nx
        qpos = -2 * np.einsum("kij,kj->ki", Qp, xy[1:])
        q[base + iX] = qpos[:, 0]
        q[base + iY] = qpos[:, 1]
        ref_state = {self.ipsi: th[1:], self.iu: np.full(N, v), self.iv: np.zeros(N), self.ir: v * ka[1:]}
        for i, wgt in self._w_state.items():
            q[base + i] = -2 * wgt * self._stage * ref_state[i]
        qw = -2 * st["r_input"] * wff
        qw[0] -= 2 * st["r_rate"] * w_prev
        q[N * nx:] = qw.ravel()
        self.prob.update(q=q, l=l, u=u, Px=Px, Ax=Ax)

    def __call__(self, y):
        """The input for the measured plant state ``y`` (:data:`STATE_OUTPUTS` order) and an
        info dict (timings, QP status, fallback, SQP iterations)."""
        t0 = time.perf_counter()
        N, nx, nu, dt, path, cap = self.N, self.nx, self.nu, self.dt, self.path, self.cap
        x0 = np.asarray(y, float)[self.perm]
        if self.delay:
            if self.held is None:  # no reset with the held input: the plant holds the feed-forward
                self.held = cap.inputs_for(path.speed, 0.0)
                self.held = np.array([float(self.held[0]), float(self.held[1])])
                self.pending = [self.held.copy() for _ in range(self.delay)]
            x0 = self._ahead(x0)
        s0, _ = self.proj(x0[self.iX], x0[self.iY])
        v = path.speed
        xy, th, ka = path.at(s0 + v * dt * np.arange(0, N + 1))
        th = th + 2 * math.pi * round((x0[self.ipsi] - th[0]) / (2 * math.pi))
        wl, wr = cap.inputs_for(v, v * ka[:N])
        wff = np.column_stack([wl, wr])
        ref = (xy, th, ka, wff, v)
        Ubar = np.clip(wff, self.lo, self.hi) if self.Ubar is None else self.Ubar
        w_prev = self.w_prev if self.w_prev is not None else wff[0]
        z0 = self.z
        Xguess = None
        if (not self.substeps and self.Xguess is not None
                and np.max(np.abs(x0 - self.x1_pred) / self.scale) <= 1.0):
            Xguess = self.Xguess
        info_batched = Xguess is not None
        t1 = time.perf_counter()
        t_lin = t_disc = t_build = t_qp = 0.0
        info = {"fallback": "", "sqp": 0, "iter": 0, "batched": info_batched}
        X = W = None
        converged = False
        for it in range(self.sqp):
            # a sequential QP: linearise along the nominal, solve, and again along the solution
            # while it moved more than sqp_tol from the nominal inputs
            c0 = time.perf_counter()
            Xlin, Ad, Bd, c, t_fmu = self._linearize(x0, w_prev, Ubar, Xguess)
            Xguess = None  # further iterations roll out
            c1 = time.perf_counter()
            self._update(x0, w_prev, Ubar, ref, Ad, Bd, c)
            if z0 is not None:
                self.prob.warm_start(x=z0)
            c2 = time.perf_counter()
            res = self.prob.solve(raise_error=False)
            c3 = time.perf_counter()
            t_lin += t_fmu
            t_disc += c1 - c0 - t_fmu
            t_build += c2 - c1
            t_qp += c3 - c2
            info["sqp"] = it + 1
            info["iter"] += int(res.info.iter)
            info["status"] = res.info.status
            if not (res.info.status in SOLVED and res.x is not None and np.all(np.isfinite(res.x))):
                X = W = None
                break
            z0 = np.asarray(res.x)
            X = z0[:N * nx].reshape(N, nx)
            W = z0[N * nx:].reshape(N, nu)
            # how far the solution moved from the linearisation: inputs, and states (scaled)
            moved = max(float(np.max(np.abs(W - Ubar))) / self.sqp_tol,
                        float(np.max(np.abs(X[:-1] - Xlin[1:N]) / self.scale)))
            Ubar = W.copy()
            if moved <= 1.0:
                converged = True
                break
        w = self._commit(x0, X, W, Xlin, Ubar, w_prev, converged, info)
        t6 = time.perf_counter()
        info.update(t_ref=t1 - t0, t_lin=t_lin, t_disc=t_disc, t_build=t_build, t_qp=t_qp,
                    t_total=t6 - t0, s=s0)
        return w, info

    def _commit(self, x0, X, W, Xlin, Ubar, w_prev, converged, info):
        """The input to apply (the plan's first, or the fallback's, within the bounds and rate
        limits), and the next period's nominal inputs, warm start and prediction."""
        if W is not None:
            w = W[0].copy()
            self.pred = np.vstack([x0, X])
            self.plan = W.copy()
        else:
            # not solved: the nominal plan (the previous plan shifted; the feed-forward at the start)
            W = Ubar
            X = Xlin[1:]
            w = W[0].copy()
            info["fallback"] = "previous plan" if self.Ubar is not None else "feed-forward"
            self.pred = None
        # next period's nominal inputs and warm start: this plan shifted by one period
        self.Ubar = np.vstack([W[1:], W[-1:]])
        self.z = np.concatenate([np.vstack([X[1:], X[-1:]]).ravel(), self.Ubar.ravel()])
        # the next period may linearise along this prediction if it converged and comes true
        self.Xguess = X[1:].copy() if converged else None
        self.x1_pred = X[0].copy()
        w = np.clip(np.clip(w, w_prev - self.dw, w_prev + self.dw), self.lo, self.hi)
        self.w_prev = w.copy()
        if self.delay:
            self.held = self.pending.pop(0)
            self.pending.append(w.copy())
        return w
