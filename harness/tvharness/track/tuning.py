"""The two controllers' tuning: defaults and the keys a path spec may override
(``[mpc]``, ``[pure_pursuit]``), with their ranges. docs/track.md explains each value
and how it was chosen."""
from __future__ import annotations

#: key -> (lower bound, upper bound, integer?)
MPC_KEYS = {
    "dt": (1e-3, 1.0, False),          # control period (s): one plant doStep, one QP
    "horizon": (2, 200, True),         # prediction steps N
    "q_lateral": (0.0, 1e12, False),   # 1/m^2: lateral error to the reference point
    "q_longitudinal": (0.0, 1e12, False),  # 1/m^2: along-path error to the reference point
    "q_heading": (0.0, 1e12, False),   # 1/rad^2
    "q_speed": (0.0, 1e12, False),     # (s/m)^2: forward speed u to the path speed
    "q_lateral_speed": (0.0, 1e12, False),  # (s/m)^2: lateral speed v to 0
    "q_yaw_rate": (0.0, 1e12, False),  # (s/rad)^2: yaw rate to speed * curvature
    "terminal": (0.0, 1e6, False),     # the last stage's state weights times this
    "r_input": (0.0, 1e12, False),     # (s/rad)^2: inputs to the feed-forward
    "r_rate": (0.0, 1e12, False),      # (s/rad)^2: input change per period
    "trust": (0.0, 1e4, False),        # rad/s: |w_k - nominal w_k| bound (0: none), the linear model's trust region
    "sqp_iterations": (1, 20, True),   # QPs per period at most (re-linearised along the last solution)
    "sqp_tol": (0.0, 1e4, False),      # rad/s: another QP while the solution moved more than this
    "substeps": (0, 50, True),         # the nominal rollout: ROS2 steps per period, 0 linearised (default: auto)
    "corridor": (0.0, 1e3, False),     # m: hard |lateral error| bound on the predictions (0: none)
    "delay": (0, 50, True),            # periods of input latency the MPC compensates (predicts through)
    "max_iter": (10, 1e6, True),       # OSQP iterations
    "eps": (1e-10, 1e-1, False),       # OSQP absolute and relative tolerance
}

MPC_DEFAULTS = {
    "dt": 0.1, "horizon": 20,
    "q_lateral": 1.0e4, "q_longitudinal": 1.0e3, "q_heading": 20.0,
    "q_speed": 1.0e4, "q_lateral_speed": 0.0, "q_yaw_rate": 1.0,
    "terminal": 5.0,
    "r_input": 1e-3, "r_rate": 0.05,
    "trust": 1.0, "sqp_iterations": 3, "sqp_tol": 0.1, "substeps": None, "corridor": 0.0, "delay": 0,
    "max_iter": 4000, "eps": 1e-5,
}

PP_KEYS = {
    "dt": (1e-3, 1.0, False),          # control period (s)
    "lookahead": (1e-3, 100.0, False),  # m: the shortest distance along the path to the goal point (L_min)
    "lookahead_gain": (0.0, 100.0, False),  # s: L = max(lookahead, lookahead_gain * |u|), u the forward speed
}

PP_DEFAULTS = {"dt": 0.1, "lookahead": 0.05, "lookahead_gain": 0.0}


def mpc_tuning(overrides: dict) -> dict:
    t = dict(MPC_DEFAULTS)
    t.update(overrides or {})
    return t


def pp_tuning(overrides: dict) -> dict:
    t = dict(PP_DEFAULTS)
    t.update(overrides or {})
    return t
