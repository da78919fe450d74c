"""Linear time-varying MPC for path tracking (a QP per control period, solved by OSQP).

Every period ``dt``, from the measured state ``x0``:

1. *Reference.* The vehicle's progress ``s0`` on the path (:class:`tvharness.paths.Projector`);
   reference points at ``s0 + v dt k`` (k = 1..N, ``v`` the path speed): position,
   heading, forward speed ``v``, yaw rate ``v kappa``; the feed-forward inputs of the
   curvature through the plant's identified steady-state gains (:class:`.plant.Capability`).
2. *Nominal trajectory.* The previous period's predicted states and inputs shifted by
   one (the first period: the reference states and feed-forward inputs), its first
   state replaced by ``x0``.
3. *Linearisation along it.* At each nominal point k = 0..N-1 the model's right-hand
   side ``f`` and exact Jacobians ``A_k, B_k`` (the FMU's Model Exchange directional
   derivatives, :class:`tvharness.linearize.MeModel`), discretised by zero-order hold
   with the drift (:func:`tvharness.linearize.zoh`): ``x_{k+1} = Ad_k x_k + Bd_k w_k + c_k``.
4. *QP.* Decision variables ``x_1..x_N, w_0..w_{N-1}``; cost: lateral and along-path
   position error to the reference (weights in the path's frame at each point),
   heading, speed and yaw-rate errors, inputs to the feed-forward, input changes
   (``w_{-1}`` the input applied last); the last stage's state weights times
   ``terminal``. Constraints: the dynamics, input bounds, rate limits
   ``|w_k - w_{k-1}| <= rate_max dt``, and optionally a corridor ``|lateral error| <=
   corridor`` on the predicted positions (hard). The sparsity is fixed; every period
   only values change (``OSQP.update``), warm-started from the shifted solution.
5. *Apply* ``w_0``. A QP that OSQP does not solve (primal infeasible, iteration limit,
   ...) is recorded for that period with its status and the controller falls back
   visibly: the previous plan's next input (or the last input, held), within the
   bounds and rate limits.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from ..linearize import state_output, zoh
from ..paths import Projector
from .plant import STATE_OUTPUTS

#: OSQP statuses whose solution is applied
SOLVED = ("solved", "solved inaccurate")


class Mpc:
    name = "mpc"
    label = "LTV MPC (OSQP)"

    def __init__(self, model, path, cap, tuning: dict):
        import osqp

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
        self._build()
        self.prob = osqp.OSQP()
        self.prob.setup(self.P, np.zeros(self.n), self.A, self.l, self.u, verbose=False,
                        eps_abs=tuning["eps"], eps_rel=tuning["eps"], max_iter=int(tuning["max_iter"]),
                        polish=False, warm_starting=True, check_termination=10,
                        eps_prim_inf=1e-6, eps_dual_inf=1e-6)
        self.reset(None, None)

    # -- structure -------------------------------------------------------------
    def _build(self):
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
        a_init = np.concatenate([self._const_A, np.zeros(N if self.corridor > 0 else 0)])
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
        self.Xbar = None
        self.Ubar = None
        self.z = None
        self.w_prev = None if w_prev is None else np.asarray(w_prev, float)

    def __call__(self, y):
        """The input for the measured plant state ``y`` (:data:`STATE_OUTPUTS` order) and an
        info dict (timings, QP status, fallback)."""
        t0 = time.perf_counter()
        N, nx, nu, dt, path, cap = self.N, self.nx, self.nu, self.dt, self.path, self.cap
        x0 = np.asarray(y, float)[self.perm]
        s0, _ = self.proj(x0[self.iX], x0[self.iY])
        v = path.speed
        sk = s0 + v * dt * np.arange(0, N + 1)
        xy, th, ka = path.at(sk)
        wrap = 2 * math.pi * round((x0[self.ipsi] - th[0]) / (2 * math.pi))
        th = th + wrap
        wl, wr = cap.inputs_for(v, v * ka[:N])
        wff = np.column_stack([wl, wr])
        if self.Xbar is None:
            Xbar = np.zeros((N, nx))
            Xbar[:, self.iX], Xbar[:, self.iY], Xbar[:, self.ipsi] = xy[:N, 0], xy[:N, 1], th[:N]
            Xbar[:, self.iu] = v
            Xbar[:, self.ir] = v * ka[:N]
            Ubar = wff.copy()
        else:
            Xbar, Ubar = self.Xbar, self.Ubar
        Xbar[0] = x0
        w_prev = self.w_prev if self.w_prev is not None else wff[0]
        t1 = time.perf_counter()
        F, Ac, Bc = self.model.jacobians_along(Xbar, Ubar)
        t2 = time.perf_counter()
        Ad, Bd, gd = zoh(Ac, Bc, dt, F)
        c = Xbar + gd - np.einsum("kij,kj->ki", Ad, Xbar) - np.einsum("kij,kj->ki", Bd, Ubar)
        t3 = time.perf_counter()
        # constraint values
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
        lo[0] = np.maximum(lo[0], w_prev - self.dw)
        hi[0] = np.minimum(hi[0], w_prev + self.dw)
        l[m0:m0 + N * nu], u[m0:m0 + N * nu] = lo.ravel(), hi.ravel()
        m1 = m0 + N * nu
        l[m1:m1 + (N - 1) * nu] = -self.dw
        u[m1:m1 + (N - 1) * nu] = self.dw
        m2 = m1 + (N - 1) * nu
        if self.corridor > 0:
            ref = np.einsum("ki,ki->k", nrm, xy[1:])
            l[m2:m2 + N] = ref - self.corridor
            u[m2:m2 + N] = ref + self.corridor
        # cost: position block in the path frame, then the other states, then inputs
        st = self.t
        Qp = (st["q_lateral"] * nrm[:, :, None] * nrm[:, None, :]
              + st["q_longitudinal"] * tan[:, :, None] * tan[:, None, :]) * self._stage[:, None, None]
        iX, iY = self.iX, self.iY
        a, b = (0, 1) if iX < iY else (1, 0)
        Pp = np.column_stack([Qp[:, a, a], Qp[:, a, b], Qp[:, b, b]]) * 2
        Px = np.concatenate([Pp.ravel(), self._P_o, self._P_w])[self._perm_P]
        q = np.zeros(self.n)
        xs = np.arange(1, N + 1)
        base = (xs - 1) * nx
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
        if self.z is not None:
            self.prob.warm_start(x=self.z)
        t4 = time.perf_counter()
        res = self.prob.solve(raise_error=False)
        t5 = time.perf_counter()
        status = res.info.status
        info = {"status": status, "iter": int(res.info.iter), "fallback": ""}
        if status in SOLVED and res.x is not None and np.all(np.isfinite(res.x)):
            z = np.asarray(res.x)
            X = z[:N * nx].reshape(N, nx)
            W = z[N * nx:].reshape(N, nu)
            w = W[0]
            # next period's nominal: the prediction and the plan shifted by one period
            self.Xbar = X.copy()
            self.Ubar = np.vstack([W[1:], W[-1:]])
            self.pred = np.vstack([x0, X])
        elif self.Ubar is not None:
            # the previous plan's next input; the nominal shifts on by one period
            w = self.Ubar[0].copy()
            info["fallback"] = "previous plan"
            self.Xbar = np.vstack([Xbar[1:], Xbar[-1:]])
            self.Ubar = np.vstack([self.Ubar[1:], self.Ubar[-1:]])
            self.pred = None
        else:
            w = w_prev.copy()
            info["fallback"] = "hold"
            self.pred = None
        if self.Xbar is not None:
            self.z = np.concatenate([np.vstack([self.Xbar[1:], self.Xbar[-1:]]).ravel(), self.Ubar.ravel()])
        w = np.clip(np.clip(w, w_prev - self.dw, w_prev + self.dw), self.lo, self.hi)
        self.w_prev = w.copy()
        t6 = time.perf_counter()
        info.update(t_ref=t1 - t0, t_lin=t2 - t1, t_disc=t3 - t2, t_build=t4 - t3, t_qp=t5 - t4,
                    t_total=t6 - t0, s=s0)
        return w, info
