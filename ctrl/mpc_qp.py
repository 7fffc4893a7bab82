"""Constrained MPC auxiliary law (``mpc-qp``): eq. (9)'s cost as a QP with limits.

The paper motivates MPC by its "better tracking performance in constrained
environment" but solves eq. (9) in closed form, unconstrained. This law keeps
the paper's prediction model and cost (``armlaws.ctrl.mpc.design``: the same F, Phi,
H = Phi^T Phi + r_w I) and solves, at every control step, a quadratic program
over the moves dU of all joints at once (``armlaws.ctrl.mpc_qp_problem``), through
``qpsolvers`` with ProxQP (``proxsuite``) as the default backend. Constraints:
torque (the controller model's effort limits), rate of u_c, u_c, and soft joint
position limits on the predicted outputs with slack. Only the first move is
applied; u_c accumulates it (eq. 11). With ``form = "positional"``
(``armlaws.ctrl.mpc``) the QP is over the inputs U instead, and the first one
is u_c.

Approximation: the torque constraint holds M(q) and the bias g + V at their
values at the current state over the horizon (``armlaws.ctrl.mpc_qp_problem``), so
only the first move's torque, the one applied, is exact.

Each solve is warm-started from the previous solution shifted by one move.

ProxQP 0.8.0 can report feasible QPs as primal infeasible at its default
``eps_primal_inf`` = 1e-4 when the cost's scale is small against the
constraints' (upstream proxsuite issue 445), and that threshold cannot be set
through ``proxsuite.proxqp.dense.solve``. Two measures keep it away: the
problem is scaled (torque rows in fractions of the effort limit; the cost
multiplied by ``cost_scale``, by default ``1 / max diag(H)`` so the Hessian's
largest diagonal entry is 1, which moves no minimiser), and the solver's
tolerances are set explicitly (``SOLVER_OPTIONS``). Every returned solution is
checked against the constraints before use. Measured on this machine with
ProxQP 0.8.0 (dense backend):

- on the logged ED7220C tight-limit sequence of benchmarks/bench_mpc_qp.py
  (401 QPs solved whole), with the cost multiplied by 1e-6 it reports 27 of
  them primal infeasible although each is solved at scale 1 (their returned
  x violates rows by up to 17 in scaled units); at scales 1 to 1e-4, and at
  the default scale, all 401 are solved;
- the soft joint limits checked every 5 samples (20 rows per joint and side,
  nearly parallel, all sharing the joint's slack) made it report primal
  infeasible at 234 of the 401 steps of the default 1 rad step, where the
  shoulder's reference lies beyond its limit (every such QP is feasible:
  daqp, quadprog, piqp, osqp and clarabel solved each); checked every 25
  samples (``limit_stride``, 4 rows), none fails in that run nor in any
  scenario of ``armlaws robustness``.

Fallback, when a solve fails (no solution, an exception, a non-finite or
infeasible result): (1) the last feasible plan shifted, i.e. its move for the
current step, while one remains (Nc - 1 steps); else (2) the paper's
unconstrained move ``K_y r - K_mpc x``; then (3) saturation: rate and u_c
limits clip the move, and if the torque of eq. (10) at the current state
still exceeds the effort limit, u_c is chosen to apply the clipped torque,
``u_c = M^-1 (clip(tau) - b) + v + q``. Each failed step is logged in
``event_log["qp_failure"]`` (one entry per control step, 1.0 on failure),
which becomes a trajectory column and ``metrics["qp_failures"]``; the run
never stops on a failed solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib.metadata import version

import numpy as np
import pinocchio as pin
from proxsuite import proxqp

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, Text, setting
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.mpc import MPCSettings, design
from armlaws.ctrl.mpc_qp_problem import ConstrainedMPCProblem

MAX_SCREEN_ROUNDS = 3  # [1] restricted solves before the full problem is solved

# Tolerances per qpsolvers backend, set deliberately (the scaled problem's
# rows are O(1): torque in fractions of its limit, outputs in rad). ``eps`` is
# MPCQPSettings.eps_abs; relative tolerances are off so the absolute one is
# what the check below accepts. Backends not listed run with their defaults.
SOLVER_OPTIONS = {
    "proxqp": lambda eps: {"eps_abs": eps, "eps_rel": 0.0, "backend": "dense"},
    "osqp": lambda eps: {"eps_abs": eps, "eps_rel": 0.0, _osqp_polish(): True, "max_iter": 20000},
    "piqp": lambda eps: {"eps_abs": eps, "eps_rel": 0.0},
    "clarabel": lambda eps: {"tol_feas": eps, "tol_gap_abs": eps, "tol_gap_rel": 0.0},
    "daqp": lambda eps: {"primal_tol": eps},
}


def _osqp_polish() -> str:
    """OSQP >= 1.0 renamed its ``polish`` setting ``polishing``."""
    return "polishing" if int(version("osqp").split(".")[0]) >= 1 else "polish"


@dataclass(frozen=True)
class MPCQPSettings(MPCSettings):
    """Settings of the constrained MPC: the paper's MPC's (``MPCSettings``), then the QP's."""

    solver: str = setting("proxqp", check=Text(), flag="--solver",
                          help="qpsolvers backend (default proxqp; qpsolvers.available_solvers)")
    rate_limit: float = setting(np.inf, unit="rad/s", check=Number(lo=0.0, lo_open=True, finite=False),
                                flag="--rate-limit", metavar="RAD_S",
                                help="bound on |du_c| / T (default inf: none)")
    u_min: float = setting(-np.inf, unit="rad", check=Number(finite=False), help="lower bound on u_c; -inf: none")
    u_max: float = setting(np.inf, unit="rad", check=Number(finite=False), help="upper bound on u_c; inf: none")
    torque_horizon: int = setting(0, unit="samples", check=Integer(lo=0),
                                  help="moves whose predicted torque is bounded; 0: all Nc")
    limit_stride: int = setting(25, unit="samples", check=Integer(lo=1),
                                help="outputs checked against joint limits every 125 ms (module docstring)")
    slack_linear: float = setting(1.0e2, unit="1/rad", check=Number(lo=0.0, lo_open=True),
                                  help="rho_l, linear slack weight (estimate: > typical multipliers)")
    slack_quadratic: float = setting(1.0e3, unit="1/rad^2", check=Number(lo=0.0, lo_open=True),
                                     help="rho_q, quadratic slack weight")
    cost_scale: float = setting(0.0, unit="1", check=Number(lo=0.0),
                                help="factor on the whole cost (same minimiser); 0: 1 / max diag(H)")
    eps_abs: float = setting(1.0e-7, unit="1", check=Number(lo=0.0, lo_open=True),
                             help="solver tolerance on the scaled rows (1e-7 of the effort limit)")
    accept_tol: float = setting(1.0e-6, unit="1", check=Number(lo=0.0, lo_open=True),
                                help="largest scaled constraint residual accepted from a solver")
    torque_margin: float = setting(1.0e-5, unit="1", check=Number(lo=0.0, hi=1.0, hi_open=True),
                                   help="fraction of the effort limit held back, so that solver tolerance "
                                        "(accept_tol) never lifts |tau| above the limit itself")
    screening: bool = setting(True, check=Boolean(),
                              help="skip the solver when eq. (9) is feasible; else solve on active rows")
    screen_margin: float = setting(0.05, unit="1", check=Number(lo=0.0, lo_open=True),
                                   help="rows within this of active (scaled: 5 % of a limit) kept")

    def validate(self):
        super().validate()
        if not (self.u_min < self.u_max):
            raise ConfigError(f"u_min={self.u_min!r} must be below u_max={self.u_max!r} [rad]")
        if not self.torque_horizon <= self.n_c:
            raise ConfigError(f"torque_horizon={self.torque_horizon} must lie in 0..Nc={self.n_c}")
        if not self.limit_stride <= self.n_p:
            raise ConfigError(f"limit_stride={self.limit_stride} must lie in 1..Np={self.n_p}")

    def mpc_settings(self) -> MPCSettings:
        return MPCSettings(n_p=self.n_p, n_c=self.n_c, r_w=self.r_w, control_period=self.control_period,
                           form=self.form, beyond_nc=self.beyond_nc)


def check_solver(name: str) -> None:
    """ConfigError unless ``name`` is an installed qpsolvers backend."""
    import qpsolvers  # qpsolvers and scipy.sparse (0.3-0.5 s) only when mpc-qp runs, not at start-up

    if name not in qpsolvers.available_solvers:
        raise ConfigError(
            f"solver={name!r} is not an installed qpsolvers backend; installed: "
            f"{', '.join(qpsolvers.available_solvers) or 'none'}"
        )


class MPCQP(AuxiliaryLaw):
    """The paper's MPC with constraints, solved as a QP each control step.

    Parameters
    ----------
    settings : MPCQPSettings
    model : armlaws.sim.model.robot.Robot
        The controller's model: M(q) and g + V for the torque constraint, the
        effort limits [N m] (as set in the model, e.g. scaled by
        ``--effort-scale``) and the joint position limits [rad].

    Attributes
    ----------
    event_log : dict
        ``{"qp_failure": [0.0 or 1.0 per control step]}``.
    failures : list of (float, str)
        Time [s] and reason of each failed solve.
    solve_times : list of float
        Wall time [s] of each solver call.
    last_slack : numpy.ndarray
        Slacks [rad] of the last accepted solution, shape (nv,).
    """

    name = "mpc-qp"
    settings_class = MPCQPSettings
    needs_model = True

    def __init__(self, settings: MPCQPSettings = MPCQPSettings(), model=None):
        if model is None:
            raise ConfigError("law 'mpc-qp' needs the controller's robot model (M(q), g + V, "
                              "effort and position limits): MPCQP(settings, model=robot)")
        check_solver(settings.solver)
        self.settings = settings
        self.design = design(settings.mpc_settings())
        self.model = model
        limits = model.limits
        self.effort_limit = np.asarray(limits.effort, dtype=float)
        if not np.all(self.effort_limit > 0):
            raise ConfigError(f"effort limits {self.effort_limit.tolist()} N m must be positive "
                              "for mpc-qp (check the URDF's <limit effort>)")
        self.problem = ConstrainedMPCProblem(
            self.design, self.effort_limit, limits.lower, limits.upper,
            rate_limit=settings.rate_limit, u_min=settings.u_min, u_max=settings.u_max,
            torque_horizon=settings.torque_horizon or settings.n_c,
            torque_margin=settings.torque_margin,
            limit_stride=settings.limit_stride, slack_linear=settings.slack_linear,
            slack_quadratic=settings.slack_quadratic,
            cost_scale=settings.cost_scale or 1.0 / float(np.max(np.diag(self.design.H))),
        )
        self._options = SOLVER_OPTIONS.get(settings.solver, lambda eps: {})(settings.eps_abs)
        if settings.solver == "proxqp":
            self._warm_option = {"initial_guess": proxqp.InitialGuess.WARM_START}
        else:
            self._warm_option = {}
        self._pin_model = model.model
        self._pin_data = model.model.createData()
        self._K_y, self._K_mpc = self.design.K_y, self.design.K_mpc
        self._incremental = settings.incremental
        self.reset(np.zeros(model.nv), np.zeros(model.nv))

    # -- the AuxiliaryLaw interface -----------------------------------------

    def reset(self, q0, v0) -> None:
        nv = self.problem.nv
        self._q_prev = np.array(q0, dtype=float)
        self._v_prev = np.array(v0, dtype=float)
        self._u = np.array(q0, dtype=float)  # holds the joints at rest at q0 (as armlaws.ctrl.mpc)
        self._plan = None  # (nv, Nc) last feasible moves
        self._plan_age = 0  # control steps since that plan was solved
        self._z = None  # last accepted QP solution
        self._active = np.zeros(0, dtype=int)  # rows near active at the last solution
        self.qp_calls = 0  # solver calls in the last step
        self.last_slack = np.zeros(nv)
        self.event_log = {"qp_failure": []}
        self.failures = []
        self.solve_times = []

    def update(self, t, q, v, q_ref):
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        xm = np.column_stack([q, v])
        x = np.column_stack([q - self._q_prev, v - self._v_prev, q]) if self._incremental else xm
        M, bias = self.dynamics(q, v)
        r = np.broadcast_to(np.asarray(q_ref, dtype=float), q.shape)
        z, reason = self.solve(x, xm, self._u, r, M, bias)
        if z is not None:
            u = self._u + self._plan[:, 0] if self._incremental else self._plan[:, 0].copy()
        else:
            self.failures.append((float(t), reason))
            u = self._fallback(x, xm, r, M, bias)
        self.event_log["qp_failure"].append(0.0 if z is not None else 1.0)
        self._q_prev, self._v_prev = q.copy(), v.copy()
        self._u = u
        return u.copy()

    def describe(self) -> dict:
        s, d, p = self.settings, self.design, self.problem
        reasons = sorted({reason for _, reason in self.failures})
        return {
            "n_p": s.n_p, "n_c": s.n_c, "r_w": s.r_w, "control_period_s": s.control_period,
            "form": s.form, "beyond_nc": s.beyond_nc,
            "K_y": d.K_y, "K_mpc": d.K_mpc.tolist(), "spectral_radius": d.spectral_radius,
            "solver": s.solver, "solver_options": {k: v for k, v in self._options.items()},
            "effort_limit_Nm": self.effort_limit.tolist(),
            "rate_limit_rad_s": s.rate_limit if np.isfinite(s.rate_limit) else None,
            "u_limits_rad": [s.u_min if np.isfinite(s.u_min) else None,
                             s.u_max if np.isfinite(s.u_max) else None],
            "torque_horizon": p.n_tau, "limit_stride": s.limit_stride,
            "qp_variables": p.n, "qp_failure_reasons": reasons[:5],
            "median_solve_time_s": float(np.median(self.solve_times)) if self.solve_times else None,
        }

    # -- internals --------------------------------------------------------

    def dynamics(self, q, v):
        """M(q) (nv, nv) [kg m^2] and b = g + V (nv,) [N m] of the controller's model."""
        m, d = self._pin_model, self._pin_data
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        return M, pin.nonLinearEffects(m, d, q, v).copy()

    def _warm_start(self):
        """The previous solution shifted by one move; the new last move is what the
        prediction assumed beyond Nc (dU = 0; positional: U held, or 0)."""
        if self._z is None:
            return None
        dU, slack = self.problem.unpack(self._z)
        shifted = np.zeros_like(dU)
        shifted[:, :-1] = dU[:, 1:]
        if not self._incremental and self.settings.beyond_nc == "hold":
            shifted[:, -1] = dU[:, -1]
        return self.problem.pack(shifted, slack)

    def solve(self, x, xm, u_prev, r, M, bias):
        """Solve one step's QP; on success remember it (plan, warm start, slacks).

        Parameters are those of ``ConstrainedMPCProblem.build``. Returns
        ``(z, None)`` with the accepted solution, or ``(None, reason)``.
        """
        self._u = np.asarray(u_prev, dtype=float)
        z, reason = self._solve(x, xm, r, M, bias)
        if z is not None:
            dU, slack = self.problem.unpack(z)
            self._plan, self._plan_age, self._z = dU.copy(), 0, z
            self.last_slack = slack.copy()
        return z, reason

    def _solve(self, x, xm, r, M, bias):
        """(z, None) on an accepted solution, (None, reason) otherwise.

        With ``screening``: if eq. (9)'s closed-form minimiser meets every
        constraint it is the QP's solution (a convex QP's unconstrained
        minimiser, when feasible, is its optimum) and no solver is called.
        Otherwise the solver gets the rows within ``screen_margin`` of active
        at that minimiser or active at the previous solution, over the joints
        those rows involve and the joints whose box bounds (rate, or the
        positional form's u_c) are near active (the others keep eq. (9)'s
        moves: the cost is separable); the result is checked against every row, violated rows are
        added, and the QP solved again (after ``MAX_SCREEN_ROUNDS`` rounds,
        the whole QP).
        """
        start = time.perf_counter()
        full = self.problem.build(x, xm, self._u, r, M, bias)
        self.qp_calls = 0
        try:
            if not self.settings.screening:
                return self._call(full)
            z0 = self.problem.unconstrained(x, r)
            slack0 = full.G @ z0 - full.h
            if self.problem.residual(full, z0) == 0.0:
                self._active = np.zeros(0, dtype=int)
                return z0, None
            margin = self.settings.screen_margin
            rows = np.union1d(np.flatnonzero(slack0 > -margin), self._active)
            rows = np.union1d(rows, self.problem.slack_rows)
            boxed = self.problem.box_joints(full, z0, margin)  # bounds that are no rows
            for _ in range(MAX_SCREEN_ROUNDS):
                sub, cols = self.problem.reduced(full, rows, z0, boxed)
                z_sub, reason = self._call(sub, cols)
                if z_sub is None:
                    return None, reason
                z = z0.copy()
                z[cols] = z_sub
                slack = full.G @ z - full.h
                missing = np.setdiff1d(np.flatnonzero(slack > self.settings.accept_tol), rows)
                if missing.size == 0:
                    self._active = np.flatnonzero(slack > -margin)
                    return z, None
                rows = np.union1d(rows, np.flatnonzero(slack > -margin))
            return self._call(full)
        finally:
            self.solve_times.append(time.perf_counter() - start)

    def _call(self, problem, cols=None):
        """One qpsolvers call on ``problem`` (over ``z[cols]``, default all of z):
        (solution, None) if accepted, else (None, reason). A warm-started call that is not
        accepted is retried once cold: ProxQP 0.8.0 reports some feasible QPs primal
        infeasible from a shifted warm start that it solves from a cold one (seen with the
        positional form under rate and u_c limits)."""
        warm = self._warm_start()
        if warm is not None and cols is not None:
            warm = warm[cols]
        z, reason = self._call_once(problem, warm)
        if z is None and warm is not None:
            z, reason = self._call_once(problem, None)
        return z, reason

    def _call_once(self, problem, warm):
        options = dict(self._options)
        if warm is not None:
            options.update(self._warm_option)
        self.qp_calls += 1
        import qpsolvers  # loaded at the design (check_solver): a look-up here

        try:
            solution = qpsolvers.solve_problem(problem, solver=self.settings.solver,
                                               initvals=warm, **options)
        except Exception as exc:  # a backend may raise its own kinds; the run goes on
            return None, f"{type(exc).__name__}: {exc}"[:200]
        z = solution.x
        if not solution.found or z is None:
            return None, _status(solution)
        if not np.all(np.isfinite(z)):
            return None, "non-finite solution"
        residual = self.problem.residual(problem, z)
        if residual > self.settings.accept_tol:
            return None, f"constraint residual {residual:.2e} > accept_tol"
        return z, None

    def _fallback(self, x, xm, r, M, bias):
        """u_c [rad] after a failed solve (module docstring: plan, then saturation)."""
        self._plan_age += 1
        if self._plan is not None and self._plan_age < self.settings.n_c:
            move = self._plan[:, self._plan_age].copy()  # the last feasible plan, shifted
        else:
            self._plan = None
            move = self._K_y * r - x @ self._K_mpc  # the paper's unconstrained move (or input)
        du = move if self._incremental else move - self._u
        p = self.problem
        du = np.clip(du, -p.du_max, p.du_max)
        u = np.clip(self._u + du, p.u_min, p.u_max)
        q, v = xm[:, 0], xm[:, 1]
        tau = M @ (u - v - q) + bias  # eq. (10) at the current state
        bound = (1.0 - self.settings.torque_margin) * self.effort_limit
        if np.any(np.abs(tau) > bound):
            tau = np.clip(tau, -bound, bound)
            u = np.linalg.solve(M, tau - bias) + v + q
        return u


def _status(solution) -> str:
    info = (solution.extras or {}).get("info")
    status = getattr(info, "status", None)
    return f"no solution ({status})" if status is not None else "no solution"
