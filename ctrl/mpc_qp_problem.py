"""The quadratic program of the constrained MPC: eq. (9)'s cost over dU (or U), with constraints.

Decision vector, shape (nv Nc + nv,): the moves of every joint, joint-major,
then one slack per joint,

    z = [dU_0 (Nc), dU_1 (Nc), ..., dU_{nv-1} (Nc), s (nv)]

For the positional form (``MPCSettings.form``) the decision variables are the
inputs themselves, ``U = [u(k) ... u(k+Nc-1)]`` per joint, in the same place;
below, "moves" then means inputs and ``u_i = U_i``.

Cost, per joint, half eq. (9)'s ``J = ||R_s - F x - Phi dU||^2 + r_w ||dU||^2``
(the same minimiser) plus the slack penalty::

    1/2 dU^T H dU - dU^T Phi^T (R_s - F x) + rho_l s + 1/2 rho_q s^2

With no constraint active the minimiser is eq. (9)'s ``H^-1 Phi^T (R_s - F x)``,
``MPCDesign.plan``. The joints are decoupled except through the torque rows.

Constraints (a row is left out when its bound is infinite):

- torque, over the first ``n_tau`` moves: eq. (10) gives
  ``tau_i = M(q) (u_i - v_i - q_i) + b(q, v)`` with ``b = g + V``. The
  approximation: M and b are held at their values at the current state over
  the horizon, and ``q_i``, ``v_i`` come from the linearized joint
  ``q'' + q' + q = u_c`` (ZOH, the model the MPC predicts with). Then tau_i
  is affine in dU; for the first move (i = 0) the state is the measured one,
  so the torque applied at this sample is exact (to the controller's model).
  Rows are divided by the effort limit (each row in fractions of its limit).
- rate: ``|du_i| <= rate_limit * T`` (a box on dU); positional form:
  ``|U_i - U_{i-1}| <= rate_limit * T`` with ``U_{-1} = u_prev`` (rows);
- u_c: ``u_min <= u_prev + du_0 + ... + du_i <= u_max`` over the Nc moves
  (rows); positional form: ``u_min <= U_i <= u_max`` (a box on U);
- soft joint limits on the predicted outputs ``y = F x + Phi dU`` (the
  prediction of eq. (9)), every ``limit_stride`` samples over Np:
  ``lower - s <= y <= upper + s``, ``s >= 0``: the QP stays feasible and
  ``s`` [rad] is the reported excess.
"""

from __future__ import annotations

import numpy as np

from armlaws.ctrl.linear_joint import discretize


class ConstrainedMPCProblem:
    """Matrices of the QP fixed at design time; ``build`` fills in one control step.

    Parameters
    ----------
    design : armlaws.ctrl.mpc.MPCDesign
        The paper's MPC (prediction matrices F, Phi and H of eq. 9).
    effort_limit : array, shape (nv,)
        [N m] bound on |tau| of every joint.
    lower, upper : array, shape (nv,)
        [rad] joint position limits (soft).
    rate_limit : float or array (nv,)
        [rad/s] bound on |du_c| / T; inf for none.
    u_min, u_max : float or array (nv,)
        [rad] bounds on u_c; infinite for none.
    torque_horizon : int
        [samples] number of moves (1..Nc) whose predicted torque is bounded.
    limit_stride : int
        [samples] predicted outputs are checked against the joint limits at
        samples ``limit_stride, 2 limit_stride, ...`` up to Np.
    slack_linear, slack_quadratic : float
        rho_l [1/rad] and rho_q [1/rad^2] of the slack penalty.
    cost_scale : float
        [1] factor on the whole cost (conditioning only; same minimiser).
    torque_margin : float
        [1] the torque rows bound |tau| by ``(1 - torque_margin)`` times the limit.
    """

    def __init__(self, design, effort_limit, lower, upper, rate_limit=np.inf, u_min=-np.inf,
                 u_max=np.inf, torque_horizon=None, limit_stride=1, slack_linear=1.0e2,
                 slack_quadratic=1.0e3, cost_scale=1.0, torque_margin=0.0):
        s = design.settings
        self.design = design
        self.incremental = s.incremental
        self.n_c, self.n_p, self.T = s.n_c, s.n_p, s.control_period
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        nv = self.nv = self.effort_limit.shape[0]
        nc = self.n_c
        self.n_tau = nc if torque_horizon is None else int(torque_horizon)
        self.n_dU = nv * nc
        self.n = self.n_dU + nv
        self.lower = np.broadcast_to(np.asarray(lower, float), (nv,)).copy()
        self.upper = np.broadcast_to(np.asarray(upper, float), (nv,)).copy()
        self.du_max = np.broadcast_to(np.asarray(rate_limit, float) * self.T, (nv,)).copy()
        self.u_min = np.broadcast_to(np.asarray(u_min, float), (nv,)).copy()
        self.u_max = np.broadcast_to(np.asarray(u_max, float), (nv,)).copy()
        self.slack_linear, self.slack_quadratic = float(slack_linear), float(slack_quadratic)
        self.cost_scale = float(cost_scale)
        self.torque_bound = 1.0 - float(torque_margin)  # [1] of the effort limit

        # Cost: block-diagonal H (eq. 9), then the slack weights.
        P = np.zeros((self.n, self.n))
        P[: self.n_dU, : self.n_dU] = np.kron(np.eye(nv), design.H)
        P[self.n_dU:, self.n_dU:] = self.slack_quadratic * np.eye(nv)
        self.P = self.cost_scale * P
        self._q = np.empty(self.n)
        self._q[self.n_dU:] = self.cost_scale * self.slack_linear

        self._alpha, self._beta, self.Gamma = _acceleration_prediction(self.T, nc, self.n_tau,
                                                                       self.incremental)
        self._tri = np.tril(np.ones((nc, nc)))  # incremental: u_i - u_prev = tri[i] dU
        self._diff = np.eye(nc) - np.eye(nc, k=-1)  # positional: u_i - u_{i-1} = diff[i] U - [i=0] u_prev

        # Soft joint limits at the strided samples i = stride, 2 stride, ..., Np.
        idx = np.arange(limit_stride, self.n_p + 1, limit_stride) - 1
        n_lim = idx.size
        self._F_lim, self._Phi_lim = design.F[idx], design.Phi[idx]
        self.limit_samples = idx + 1
        self._static = self._static_rows()
        first_slack_row = 2 * nv * self.n_tau + 2 * nv * n_lim
        self.slack_rows = np.arange(first_slack_row, first_slack_row + nv)  # s >= 0, never screened
        self.n_rows = 2 * nv * self.n_tau + self._static.shape[0]
        # eq. (9) in closed form for every joint: dU = (r - F x) @ gain, gain = (H^-1 Phi^T)^T
        self._plan_gain = np.linalg.solve(design.H, design.Phi.T).T  # (Np, Nc)

    # -- the rows that do not depend on the state's M(q) ------------------

    def _static_rows(self):
        nv, nc, n = self.nv, self.n_c, self.n
        n_lim = self._Phi_lim.shape[0]
        blocks = []
        # soft limits: +-(Phi dU) - s <= +-(bound - F x); one block per side
        lim = np.zeros((2 * nv * n_lim, n))
        for j in range(nv):
            rows = slice(2 * j * n_lim, 2 * j * n_lim + n_lim)
            rows_lo = slice(rows.stop, rows.stop + n_lim)
            cols = slice(j * nc, (j + 1) * nc)
            lim[rows, cols] = self._Phi_lim
            lim[rows_lo, cols] = -self._Phi_lim
            lim[rows, self.n_dU + j] = -1.0
            lim[rows_lo, self.n_dU + j] = -1.0
        blocks.append(lim)
        # slack >= 0
        neg_s = np.zeros((nv, n))
        neg_s[:, self.n_dU:] = -np.eye(nv)
        blocks.append(neg_s)
        # incremental: u_c bounds over the control horizon, only where finite;
        # positional: rate bounds (u_c bounds are then a box on U)
        self._u_rows = []
        self._rate_rows = []
        for j in range(nv):
            if self.incremental:
                pairs = ((1.0, self.u_max[j]), (-1.0, self.u_min[j]))
                matrix, kept = self._tri, self._u_rows
            else:
                pairs = ((1.0, self.du_max[j]), (-1.0, self.du_max[j]))
                matrix, kept = self._diff, self._rate_rows
            for sign, bound in pairs:
                if np.isfinite(bound):
                    rows = np.zeros((nc, n))
                    rows[:, j * nc:(j + 1) * nc] = sign * matrix
                    blocks.append(rows)
                    kept.append((j, sign, bound))
        box = self.du_max if self.incremental else np.concatenate([self.u_min, self.u_max])
        self._has_box = bool(np.any(np.isfinite(box)))
        return np.vstack(blocks)

    # -- one control step ---------------------------------------------------

    def build(self, x, xm, u_prev, r, M, bias):
        """The QP of one control step as a ``qpsolvers.Problem``.

        Parameters
        ----------
        x : array, shape (nv, 3), or (nv, 2) for the positional form
            Augmented state per joint, ``[q - q_prev, v - v_prev, q]``, or ``[q, v]``.
        xm : array, shape (nv, 2)
            Measured ``[q, v]`` per joint [rad, rad/s].
        u_prev : array, shape (nv,)
            u_c of the previous step [rad].
        r : array, shape (nv,)
            Set point over the horizon [rad] (R_s of eq. 9).
        M : array, shape (nv, nv)
            Controller-model inertia at the measured q [kg m^2].
        bias : array, shape (nv,)
            g(q) + V(q, v) [N m].
        """
        d = self.design
        nv, nc, nt = self.nv, self.n_c, self.n_tau
        x = np.asarray(x, float)
        q = np.empty(self.n)
        q[self.n_dU:] = self.cost_scale * self.slack_linear
        err = np.asarray(r, float)[:, None] - x @ d.F.T  # R_s - F x, (nv, Np)
        q[: self.n_dU] = -self.cost_scale * (err @ d.Phi).ravel()

        # torque rows, scaled by the effort limit: row (j, i) = sum_l M[j, l] Gamma[i] dU_l / lim_j
        Ms = M / self.effort_limit[:, None]
        a_const = xm @ self._alpha.T + np.outer(u_prev, self._beta)  # (nv, n_tau)
        c = ((Ms @ a_const) + (np.asarray(bias, float) / self.effort_limit)[:, None]).ravel()
        k = nv * nt
        G = np.empty((self.n_rows, self.n))
        block = (Ms[:, None, :, None] * self.Gamma[None, :, None, :]).reshape(k, self.n_dU)
        G[:k, : self.n_dU] = block
        G[k:2 * k, : self.n_dU] = -block
        G[:2 * k, self.n_dU:] = 0.0
        G[2 * k:] = self._static

        h = np.empty(self.n_rows)
        h[:k] = self.torque_bound - c
        h[k:2 * k] = self.torque_bound + c
        free_lim = x @ self._F_lim.T  # (nv, n_lim)
        n_lim = free_lim.shape[1]
        h_lim = h[2 * k: 2 * k + 2 * nv * n_lim].reshape(nv, 2, n_lim)
        h_lim[:, 0] = self.upper[:, None] - free_lim
        h_lim[:, 1] = free_lim - self.lower[:, None]
        i = 2 * k + 2 * nv * n_lim
        h[i:i + nv] = 0.0
        i += nv
        for j, sign, bound in self._u_rows:
            h[i:i + nc] = sign * (bound - u_prev[j])
            i += nc
        for j, sign, bound in self._rate_rows:  # sign (U_0 - u_prev) <= du_max, then differences
            h[i:i + nc] = bound
            h[i] += sign * u_prev[j]
            i += nc
        lb = ub = None
        if self._has_box:
            low, high = (-self.du_max, self.du_max) if self.incremental else (self.u_min, self.u_max)
            lb = np.concatenate([np.repeat(low, nc), np.zeros(nv)])
            ub = np.concatenate([np.repeat(high, nc), np.full(nv, np.inf)])
        import qpsolvers  # qpsolvers and scipy.sparse (0.3-0.5 s) only when mpc-qp runs, not at start-up

        return qpsolvers.Problem(self.P, q, G, h, lb=lb, ub=ub)

    def unconstrained(self, x, r):
        """eq. (9)'s minimiser for every joint, as a decision vector (slacks 0), shape (n,)."""
        err = np.asarray(r, float)[:, None] - x @ self.design.F.T
        return self.pack(err @ self._plan_gain, np.zeros(self.nv))

    # -- reading a solution --------------------------------------------------

    @staticmethod
    def residual(problem, z) -> float:
        """Largest constraint violation of z in ``problem`` (scaled rows), >= 0."""
        worst = float(np.max(problem.G @ z - problem.h, initial=0.0))
        if problem.lb is not None:
            worst = max(worst, float(np.max(problem.lb - z)), float(np.max(z - problem.ub)))
        return max(worst, 0.0)

    def box_joints(self, problem, z, margin: float) -> np.ndarray:
        """Joints whose moves at ``z`` lie beyond their box bounds (``lb``/``ub``: the rate of
        the incremental form, u_c of the positional one) or within ``margin`` [1] of a bound's
        magnitude inside them."""
        if problem.lb is None:
            return np.zeros(0, dtype=int)
        n = self.n_dU
        lb, ub, moves = problem.lb[:n], problem.ub[:n], np.asarray(z, float)[:n]
        with np.errstate(invalid="ignore"):  # inf - inf where a side is unbounded
            near = (moves >= ub - margin * np.abs(ub)) | (moves <= lb + margin * np.abs(lb))
        return np.flatnonzero(near.reshape(self.nv, self.n_c).any(axis=1))

    def reduced(self, problem, rows, z_fixed, joints=()):
        """The QP on the rows ``rows`` over the joints those rows involve, and ``joints``.

        The cost is separable across joints, so a joint that no kept row
        involves (nor its box bounds, which the caller names in ``joints``:
        ``box_joints``) stays at ``z_fixed`` (eq. 9's minimiser) and drops out:
        the sub-problem has the moves and slacks of the other joints only.

        Returns ``(sub_problem, cols)``: ``z[cols]`` is what the sub-problem solves for.
        """
        rows = np.setdiff1d(np.asarray(rows, dtype=int), self.slack_rows)
        nc, n_dU = self.n_c, self.n_dU
        touched = np.zeros(self.nv, dtype=bool)
        touched[np.asarray(joints, dtype=int)] = True
        if rows.size:
            used = np.any(problem.G[rows] != 0.0, axis=0)
            touched |= used[:n_dU].reshape(self.nv, nc).any(axis=1) | used[n_dU:]
        joints = np.flatnonzero(touched)
        cols = np.concatenate([(j * nc + np.arange(nc)) for j in joints] + [n_dU + joints])
        cols = cols.astype(int)
        rows = np.concatenate([rows, self.slack_rows[joints]])
        other = np.setdiff1d(np.arange(self.n), cols)
        G = problem.G[rows]
        h = problem.h[rows] - G[:, other] @ np.asarray(z_fixed)[other]
        lb = None if problem.lb is None else problem.lb[cols]
        ub = None if problem.ub is None else problem.ub[cols]
        import qpsolvers  # qpsolvers and scipy.sparse only when mpc-qp runs

        sub = qpsolvers.Problem(problem.P[np.ix_(cols, cols)], problem.q[cols], G[:, cols], h,
                                lb=lb, ub=ub)
        return sub, cols

    def unpack(self, z):
        """(dU, s): moves (inputs, positional form) shape (nv, Nc) [rad], slacks shape (nv,) [rad]."""
        z = np.asarray(z, float)
        return z[: self.n_dU].reshape(self.nv, self.n_c), z[self.n_dU:]

    def pack(self, dU, s):
        return np.concatenate([np.asarray(dU, float).ravel(), np.asarray(s, float)])

    def predicted_outputs(self, x, dU):
        """y = F x + Phi dU per joint, shape (nv, Np) [rad]."""
        return x @ self.design.F.T + np.asarray(dU) @ self.design.Phi.T

    def predicted_torque(self, xm, u_prev, dU, M, bias):
        """tau_i = M a_i + b over the first n_tau moves, shape (n_tau, nv) [N m]."""
        a = xm @ self._alpha.T + np.outer(u_prev, self._beta) + np.asarray(dU) @ self.Gamma.T
        return (M @ a + np.asarray(bias, float)[:, None]).T


def _acceleration_prediction(T, n_c, n_tau, incremental=True):
    """Per-joint acceleration ``a_i = u_i - q_i - v_i`` over i = 0..n_tau-1 as
    ``alpha_i . [q, v] + beta_i u_prev + Gamma_i . dU``.

    Returns alpha (n_tau, 2), beta (n_tau,), Gamma (n_tau, Nc); ``u_i = u_prev +
    du_0 + ... + du_i`` (incremental) or ``u_i = U_i`` (positional: beta = 0) and
    ``[q_i, v_i]`` follow the ZOH linearized joint.
    """
    Am, Bm, _ = discretize(T)
    Bm = Bm[:, 0]
    e = np.ones(2)  # a = u - [1, 1] . [q, v]
    S = np.tril(np.ones((n_c, n_c))) if incremental else np.eye(n_c)  # u_l = [u_prev +] S[l] dU
    carry = 1.0 if incremental else 0.0  # d u_l / d u_prev
    alpha = np.empty((n_tau, 2))
    beta = np.empty(n_tau)
    Gamma = np.empty((n_tau, n_c))
    Ai = np.eye(2)  # Am^i
    Xu = np.zeros(2)  # d xm_i / d u_prev
    XdU = np.zeros((2, n_c))  # d xm_i / d dU
    for i in range(n_tau):
        alpha[i] = -e @ Ai
        beta[i] = carry - e @ Xu
        Gamma[i] = S[min(i, n_c - 1)] - e @ XdU
        # advance to i + 1: xm_{i+1} = Am xm_i + Bm u_i
        Ai = Am @ Ai
        Xu = Am @ Xu + Bm * carry
        XdU = Am @ XdU + np.outer(Bm, S[min(i, n_c - 1)])
    return alpha, beta, Gamma
