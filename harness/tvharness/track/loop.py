"""The closed loop: a controller, the plant, one period at a time, and the run's figures."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .paths import Projector
from .plant import Disturbance

#: the run's time budget when the spec gives none: this many times the nominal time, plus 10 s
TIME_FACTOR = 1.5


@dataclass
class Run:
    """One controller on one path: per period ``t``, the measured state ``y``
    (:data:`STATE_OUTPUTS`), the applied input ``w``, progress ``s`` and lateral error
    ``e`` (the plant's position against the path, left positive), and the controller's
    ``info`` (timings in s, QP status, fallback); ``t_plant`` the plant step's wall time."""

    controller: str
    label: str
    path: str
    dt: float
    t: np.ndarray
    y: np.ndarray
    w: np.ndarray
    s: np.ndarray
    e: np.ndarray
    info: list
    t_plant: np.ndarray
    finished: bool
    length: float
    preds: list = field(default_factory=list)
    tuning: dict = field(default_factory=dict)

    def metrics(self) -> dict:
        e = self.e
        w = self.w
        dw = np.diff(np.vstack([w[:1], w]), axis=0) / self.dt
        tot = np.array([i["t_total"] for i in self.info]) * 1e3
        split = {k: float(np.median([i[k] for i in self.info]) * 1e3) for k in
                 ("t_ref", "t_lin", "t_disc", "t_build", "t_qp")}
        failed = [(float(self.t[k]), i["status"], i["fallback"]) for k, i in enumerate(self.info) if i["fallback"]]
        inaccurate = sum(1 for i in self.info if i["status"] == "solved inaccurate")
        return {
            "controller": self.controller, "path": self.path, "finished": self.finished,
            "progress": float(min(1.0, self.s[-1] / self.length)) if len(self.s) else 0.0,
            "time": float(self.t[-1]) if len(self.t) else 0.0, "steps": len(self.info),
            "rmse_lateral": float(np.sqrt(np.mean(e ** 2))), "max_lateral": float(np.abs(e).max()),
            "effort_rms": float(np.sqrt(np.mean(w ** 2))),
            "steer_rms": float(np.sqrt(np.mean((w[:, 1] - w[:, 0]) ** 2))),
            "rate_rms": float(np.sqrt(np.mean(dw ** 2))),
            "solve_ms_median": float(np.median(tot)), "solve_ms_p95": float(np.percentile(tot, 95)),
            "solve_ms_max": float(tot.max()),
            "split_ms_median": split,
            "plant_ms_median": float(np.median(self.t_plant) * 1e3),
            "qp_failures": len(failed), "qp_inaccurate": inaccurate,
            "failures": failed,
            "qp_iter_median": float(np.median([i["iter"] for i in self.info])),
            "sqp_mean": float(np.mean([i.get("sqp", 0) for i in self.info])),
            "linearised_along_prediction": float(np.mean([bool(i.get("batched")) for i in self.info])),
        }


def run_closed_loop(controller, path, plant, cap, dt: float, duration: float | None = None,
                    keep_predictions: int = 0, disturbance: Disturbance | None = None) -> Run:
    """Drive the plant with ``controller`` from the path's start pose at the path speed
    (inputs: the straight-ahead feed-forward) until the vehicle's progress reaches the
    path's end or the time budget is spent (then ``finished`` is False). With a
    :class:`~.plant.Disturbance`, the controller sees the state with its noise and its
    inputs reach the plant that many periods late; progress, errors and the logged state
    are the plant's true ones, the logged input the controller's."""
    nominal = path.length / path.speed
    budget = duration if duration is not None else TIME_FACTOR * nominal + 10.0
    n_max = int(math.ceil(budget / dt))
    w0 = np.array([cap.omega_c, cap.omega_c])
    y = plant.reset(path.start_pose(), path.speed, w0, t_stop=n_max * dt + 1.0)
    sensor, delay = (disturbance or Disturbance()).start(w0)
    controller.reset(y, w0)
    proj = Projector(path)
    ts, ys, ws, ss, es, infos, tp, preds = [], [], [], [], [], [], [], []
    finished = False
    t = 0.0
    for k in range(n_max):
        s, e = proj(y[0], y[1])
        if s >= path.length - 1e-9:
            finished = True
            break
        w, info = controller(sensor(y))
        if keep_predictions and k % keep_predictions == 0 and getattr(controller, "pred", None) is not None:
            preds.append((t, controller.pred[:, [controller.iX, controller.iY]].copy()))
        ts.append(t)
        ys.append(y)
        ws.append(w)
        ss.append(s)
        es.append(e)
        infos.append(info)
        c0 = time.perf_counter()
        y = plant.step(delay(w), dt)
        tp.append(time.perf_counter() - c0)
        t = (k + 1) * dt
    return Run(controller.name, controller.label, path.name, dt, np.array(ts), np.array(ys), np.array(ws),
               np.array(ss), np.array(es), infos, np.array(tp), finished, path.length, preds)
