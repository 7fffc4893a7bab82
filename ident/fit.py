"""The fit: base parameters by weighted least squares, then physically consistent standard ones.

1. **Checks** before any solve, each a one-line ``NotIdentifiable``: every joint moved (its range
   in the log at least ``min_motion``), the log has at least ``rows_per_parameter`` equations per
   base parameter, and the log's own W_1 (``armlaws.ident.base``) has full column
   rank (else the base parameters the motion does not excite are named).
2. **Weighted least squares** (Gautier's): an ordinary least-squares pass gives each joint's
   residual standard deviation sigma_j [N m]; the rows of joint j are then weighted by 1/sigma_j,
   so a noisy joint does not drown a quiet one. The base parameters' standard deviations follow
   from ``sigma^2 (W_1^T W_1)^-1`` of the weighted system.
3. **Physical consistency**: standard parameters phi that reproduce the base parameters
   (``K phi = phi_b``) with positive masses (``m >= min_mass``), a positive-definite
   pseudo-inertia per body (``J = [[tr(I)/2 1 - I, h], [h^T, m]] >= inertia_margin``, equivalent to
   a positive mass and an inertia about the centre of mass that satisfies the triangle
   inequalities, Wensing et al. 2017), non-negative armature and friction, and otherwise as near
   the prior estimates as possible (the non-identifiable directions keep the estimates). The
   semidefinite constraint is met by cutting planes: a QP (qpsolvers, ProxQP; SLSQP from
   ``scipy.optimize`` where ProxQP gives up) is solved, every
   body whose J has an eigenvalue below the margin gets the linear cut ``x^T J(phi) x >=
   margin`` along that eigenvector, and the QP is solved again. When no consistent phi meets the
   base parameters exactly (noise can put them outside the consistent set), the equality becomes
   the weighted data misfit ``||W_1 (K phi - phi_b)||^2`` and the base parameters move to the
   nearest consistent ones (``Fit.realizable`` is then False).

A solver failure, non-finite values or cuts that do not converge raise ``FitDiverged``: no
parameter file is written from such a fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers
import scipy.linalg
import scipy.optimize

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, OneOf, Settings, setting
from armlaws.ident.base import BaseParameters, base_parameters
from armlaws.ident.errors import FitDiverged, NotIdentifiable
from armlaws.ident.regressor import joint_of_row, stacked, standard_parameters

WEIGHTINGS = ("joint", "none")
RANK_TOLERANCE = 1e-8  # [1] singular value ratio of the log's column-scaled W_1 below which it is rank deficient
# [SI] scales of the prior's pull per kind of parameter, where the estimate is zero or small (estimate:
# a tenth of the ED7220C's lightest link's figures)
PRIOR_FLOOR = {"m": 0.1, "mx": 0.01, "my": 0.01, "mz": 0.01, "Ixx": 1e-4, "Ixy": 1e-4, "Iyy": 1e-4,
               "Ixz": 1e-4, "Iyz": 1e-4, "Izz": 1e-4, "Ia": 1e-2, "fv": 1e-2, "fc": 1e-2}
QP_TOLERANCE = 1e-9  # [1] ProxQP's absolute tolerance, on the scaled problem
QP_FEASIBILITY = 1e-7  # [1] a scaled constraint violated by less counts as met (the cuts then tighten)
QP_ITERATIONS = 50  # [1] ProxQP's outer iterations (an infeasible cut set costs it 10^4 inner ones per iteration)
SLSQP_ITERATIONS = 500  # [1]
PENALTY = 1e-6  # [1] weight of the prior against the data misfit when the base parameters are not realizable
FIXED_ROW = 1e-12  # [1] a constraint row this small (relative) in the null space is fixed by the base parameters
CONSISTENCY_TOLERANCE = 1e-9  # [1] an eigenvalue this far (relative to the largest) below the margin counts as met


@dataclass(frozen=True)
class FitSettings(Settings):
    """How the parameters are fitted (module docstring)."""

    weighting: str = setting("joint", check=OneOf(WEIGHTINGS), flag="--weighting",
                             help="joint: rows weighted by 1/sigma_j of a first pass (default); none: OLS")
    consistent: bool = setting(True, check=Boolean(),
                               help="find physically consistent standard parameters (else: the prior changed "
                                    "least to meet the base parameters, consistent or not)")
    min_mass: float = setting(1e-3, unit="kg", check=Number(lo=0.0, lo_open=True),
                              help="smallest mass of a body in a consistent fit")
    inertia_margin: float = setting(1e-9, unit="kg m^2", check=Number(lo=0.0),
                                    help="smallest eigenvalue of a body's pseudo-inertia in a consistent fit")
    min_motion: float = setting(0.05, unit="rad", check=Number(lo=0.0, lo_open=True), flag="--min-motion",
                                metavar="RAD", help="a joint whose range in the log is smaller never moved")
    rows_per_parameter: int = setting(10, unit="1", check=Integer(lo=1),
                                      help="equations (samples x joints) needed per base parameter")
    max_cuts: int = setting(60, unit="1", check=Integer(lo=1, hi=10000),
                            help="rounds of cutting planes before the consistent fit counts as diverged")


@dataclass
class Fit:
    """An identified model.

    Attributes
    ----------
    joint_names : list of str
    base : BaseParameters
    values : numpy.ndarray, shape (r,)
        The weighted least-squares base parameters [SI, per ``base.unit``].
    std : numpy.ndarray, shape (r,)
        Their standard deviations.
    standard : numpy.ndarray, shape (13 nv,)
        Physically consistent standard parameters phi (``regressor`` order).
    sigma : numpy.ndarray, shape (nv,)
        [N m] residual standard deviation per joint of the least-squares pass.
    nrmse : numpy.ndarray, shape (nv,)
        [1] RMS of the consistent model's torque error over the RMS of the torque, per joint, on
        the fitted data.
    realizable : bool
        The base parameters are met exactly by a consistent phi.
    cuts : int
        Cutting planes the consistency needed.
    samples : int
    coulomb_speed : float
        [rad/s] v_s of the Coulomb column.
    """

    joint_names: list
    base: BaseParameters
    values: np.ndarray
    std: np.ndarray
    standard: np.ndarray
    sigma: np.ndarray
    nrmse: np.ndarray
    realizable: bool
    cuts: int
    samples: int
    coulomb_speed: float

    @property
    def consistent_values(self) -> np.ndarray:
        """K phi of the consistent standard parameters, shape (r,)."""
        return self.base.of(self.standard)


def pseudo_inertia(pi) -> np.ndarray:
    """J of one body's ten parameters (Pinocchio's order, about the joint frame), shape (4, 4) [kg m^2, kg m, kg]."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(pi, float)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


_BASIS = np.array([pseudo_inertia(e) for e in np.eye(10)])  # J is linear in pi: J = sum_k pi_k J(e_k)


def check_motion(q, joint_names, min_motion: float) -> None:
    """NotIdentifiable naming the first joint whose range in q (n, nv) [rad] is below ``min_motion``."""
    spans = np.ptp(q, axis=0)
    for j, name in enumerate(joint_names):
        if not spans[j] >= min_motion:
            raise NotIdentifiable(f"joint {name!r} never moved: its range in the log is {spans[j]:.3g} rad, less "
                                  f"than min_motion={min_motion:g} rad, so its parameters are not identifiable")


def check_data(q, v, a, tau, nv: int) -> int:
    arrays = {"q": q, "v": v, "a": a, "tau": tau}
    for name, x in arrays.items():
        if x.ndim != 2 or x.shape[1] != nv or x.shape != q.shape:
            raise ConfigError(f"{name} has shape {x.shape}; expected (n, {nv}) like q {q.shape}")
        if not np.all(np.isfinite(x)):
            k = int(np.argmax(~np.all(np.isfinite(x), axis=1)))
            raise NotIdentifiable(f"{name} is not finite at sample {k}")
    return q.shape[0]


def rank_check(W1, base: BaseParameters) -> None:
    scale = np.linalg.norm(W1, axis=0)
    if np.any(scale == 0):
        missing = [base.base_names()[k] for k in np.flatnonzero(scale == 0)]
        raise NotIdentifiable(f"the motion does not excite {', '.join(missing[:6])}: their columns are zero in "
                              "this log")
    s = np.linalg.svd(W1 / scale, compute_uv=False)
    if s[-1] < RANK_TOLERANCE * s[0]:
        _, _, Vt = np.linalg.svd(W1 / scale)
        weak = np.argsort(-np.abs(Vt[-1]))[:3]
        raise NotIdentifiable(f"the motion does not excite every base parameter (condition number "
                              f"{s[0] / s[-1]:.3g}); the least excited direction involves "
                              f"{', '.join(base.base_names()[k] for k in weak)}")


def least_squares(W1, tau, rows, nv, weighting, floor_of: str = "data"):
    """Weighted least squares of ``W1 x = tau``, rows of joint ``rows``: a first fit gives each
    joint's noise sigma, the second weighs its rows by 1 / sigma (``weighting`` "none": 1), with a
    noise-free joint's sigma floored at 1e-9 of its torque's RMS (``floor_of`` "data": the logged
    torque's; "fit": the first fit's prediction). Returns (x, its standard deviations, sigma per
    joint, the weighted W1)."""
    scale = np.linalg.norm(W1, axis=0)
    x, *_ = np.linalg.lstsq(W1 / scale, tau, rcond=None)
    x = x / scale
    e = tau - W1 @ x
    dof = max(len(tau) - W1.shape[1], 1)
    sigma = np.sqrt(np.array([np.sum(e[rows == j] ** 2) for j in range(nv)]) * nv / dof)
    if weighting == "none":
        w = np.ones(nv)
    else:  # a noise-free joint would get an infinite weight: floor it at 1e-9 of the torque's RMS
        y = tau if floor_of == "data" else W1 @ x
        rms = np.sqrt(np.array([np.mean(y[rows == j] ** 2) for j in range(nv)]))
        w = 1.0 / np.maximum(sigma, 1e-9 * np.maximum(rms, 1e-300))
    Ww, tw = W1 * w[rows, None], tau * w[rows]
    x, *_ = np.linalg.lstsq(Ww / scale, tw, rcond=None)
    x = x / scale
    ew = tw - Ww @ x
    s2 = float(ew @ ew) / dof
    cov = s2 * np.linalg.pinv(Ww.T @ Ww)
    return x, np.sqrt(np.maximum(np.diag(cov), 0.0)), sigma, Ww


def _prior_scale(names, prior) -> np.ndarray:
    """[SI] per parameter, the size of a change the prior resists: |estimate|, at least ``PRIOR_FLOOR``."""
    floor = np.array([PRIOR_FLOOR[n.split("_", 1)[0]] for n in names])
    return np.maximum(np.abs(prior), floor)


def _bounds(names, nv, settings):
    lb = np.full(len(names), -np.inf)
    lb[10 * nv:] = 0.0  # armature, viscous and Coulomb friction
    lb[np.arange(nv) * 10] = settings.min_mass  # masses
    return lb


def _solve_qp(P, c, G, h):
    """argmin 1/2 z^T P z + c^T z subject to G z <= h, or None.

    ProxQP (through qpsolvers) first, with a bounded number of iterations; its infeasibility test
    is fragile on nearly parallel cuts at tight tolerances, so a problem it does not solve goes to
    SLSQP (``scipy.optimize``; a small dense QP: a few tens of variables and cuts)."""
    try:
        solution = qpsolvers.solve_problem(qpsolvers.Problem(P, c, G, h), solver="proxqp", eps_abs=QP_TOLERANCE,
                                           eps_rel=0.0, max_iter=QP_ITERATIONS)
    except Exception as exc:  # the backend's own errors, re-raised as ours
        raise FitDiverged(f"the consistency QP failed: {type(exc).__name__}: {exc}") from None
    if solution.found and solution.x is not None and np.all(np.isfinite(solution.x)) and \
            np.all(G @ solution.x <= h + QP_FEASIBILITY):
        return solution.x
    result = scipy.optimize.minimize(lambda z: 0.5 * z @ P @ z + c @ z, np.zeros(len(c)), jac=lambda z: P @ z + c,
                                     method="SLSQP", constraints=[{"type": "ineq", "fun": lambda z: h - G @ z,
                                                                   "jac": lambda z: -G}],
                                     options={"maxiter": SLSQP_ITERATIONS, "ftol": 1e-15})
    if np.all(np.isfinite(result.x)) and np.all(G @ result.x <= h + QP_FEASIBILITY):
        return result.x
    return None


def consistent(base: BaseParameters, values, prior, nv: int, settings: FitSettings, weights_matrix=None):
    """(phi, realizable, cuts): physically consistent standard parameters meeting ``values`` (module
    docstring, step 3); ``weights_matrix`` (rows, r) is the weighted W_1 used when they cannot.

    The QP is solved in scaled variables ``x = (phi - prior) / s`` (s: ``_prior_scale``), so that
    the prior's pull is ``|x|^2``; the equality ``K phi = values`` is eliminated
    (``x = x_0 + N z``, N an orthonormal basis of its null space), leaving inequalities only."""
    names = base.names
    s = _prior_scale(names, prior)
    Ks = base.matrix * s  # K phi = Ks x + K prior
    values = np.asarray(values, float)
    bounds = _bounds(names, nv, settings)
    finite = np.flatnonzero(np.isfinite(bounds))
    p = len(names)
    for realizable in (True, False):
        if realizable:
            x0 = np.linalg.lstsq(Ks, values - base.of(prior), rcond=None)[0]
            N = scipy.linalg.null_space(Ks)
            P, c = np.eye(N.shape[1]), N.T @ x0
        else:
            if weights_matrix is None:
                break
            M = weights_matrix @ Ks
            norm = np.linalg.norm(M, 2) ** 2
            target = weights_matrix @ (values - base.of(prior))
            x0, N = np.zeros(p), np.eye(p)
            P, c = M.T @ M / norm + PENALTY * np.eye(p), -(M.T @ target) / norm
        # phi = prior + s (x0 + N z): a row g . phi >= lo becomes -(g s N) z <= g . (prior + s x0) - lo
        rows = [np.eye(p)[i] for i in finite]
        lows = [bounds[i] for i in finite]
        for _ in range(settings.max_cuts + 1):
            G = np.array([-(g * s) @ N for g in rows])
            h = np.array([g @ (prior + s * x0) - lo for g, lo in zip(rows, lows, strict=True)])
            norms = np.linalg.norm(G, axis=1)
            fixed = norms < FIXED_ROW * np.max(norms)  # a row the equality fixes: met or not, z cannot help
            if np.any(h[fixed] < -FIXED_ROW * np.max(np.abs(h))):
                break
            z = _solve_qp(P, c, G[~fixed] / norms[~fixed, None], h[~fixed] / norms[~fixed])
            if z is None:
                break
            phi = prior + s * (x0 + N @ z)
            added = 0
            for i in range(nv):
                w, V = np.linalg.eigh(pseudo_inertia(phi[10 * i:10 * i + 10]))
                if w[0] < settings.inertia_margin - CONSISTENCY_TOLERANCE * max(1.0, w[-1]):
                    g = np.zeros(p)  # v^T J(phi) v >= margin, linear in phi: sum_k phi_k v^T J(e_k) v
                    g[10 * i:10 * i + 10] = np.einsum("i,kij,j->k", V[:, 0], _BASIS, V[:, 0])
                    rows.append(g)
                    lows.append(settings.inertia_margin)
                    added += 1
            if not added:  # bounds met to the solver's tolerance: a friction of -1e-19 is 0
                return np.maximum(phi, np.where(np.isfinite(bounds), bounds, -np.inf)), realizable, \
                    len(rows) - len(finite)
        else:
            raise FitDiverged(f"physical consistency not reached after {settings.max_cuts} rounds of cuts")
    raise FitDiverged("no physically consistent parameters found: the consistency QP is infeasible "
                      "(min_mass or inertia_margin too large for these data?)")


def fit(model, joint_names, q, v, a, tau, settings: FitSettings = FitSettings(), coulomb_speed: float = 0.05,
        prior=None, base: BaseParameters | None = None) -> Fit:
    """Identify the model from filtered samples.

    Parameters
    ----------
    model : pinocchio.Model
        The model whose structure is identified (its inertias are the prior, unless ``prior``).
    joint_names : list of str
    q, v, a, tau : array, shape (n, nv)
        [rad], [rad/s], [rad/s^2], [N m] per sample (``armlaws.ident.filtering``).
    settings : FitSettings
    coulomb_speed : float
        [rad/s] v_s of the Coulomb column.
    prior : array, shape (13 nv,), optional
        The estimates the non-identifiable directions keep (default: the model's, no friction).
    base : BaseParameters, optional
        Default: computed from the model.
    """
    nv = model.nv
    q, v, a, tau = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a, tau))
    n = check_data(q, v, a, tau, nv)
    check_motion(q, joint_names, settings.min_motion)
    base = base_parameters(model, joint_names, coulomb_speed) if base is None else base
    r = base.size
    if n * nv < settings.rows_per_parameter * r:
        need = -(-settings.rows_per_parameter * r // nv)
        raise NotIdentifiable(f"the log is too short: {n} samples x {nv} joints give {n * nv} equations for {r} "
                              f"base parameters; at least {need} samples are needed "
                              f"(rows_per_parameter={settings.rows_per_parameter})")
    W = stacked(model, q, v, a, coulomb_speed)
    W1 = base.columns(W)
    rank_check(W1, base)
    rows = joint_of_row(n, nv)
    y = tau.reshape(-1)
    values, std, sigma, Ww = least_squares(W1, y, rows, nv, settings.weighting)
    if not np.all(np.isfinite(values)):
        raise FitDiverged("the least-squares base parameters are not finite")
    prior = standard_parameters(model) if prior is None else np.asarray(prior, float)
    if settings.consistent:
        standard, realizable, cuts = consistent(base, values, prior, nv, settings, Ww)
    else:  # the base parameters met by the smallest change of the prior, consistent or not
        standard = prior + np.linalg.lstsq(base.matrix, values - base.of(prior), rcond=None)[0]
        realizable, cuts = True, 0
    predicted = W @ standard
    nrmse = torque_nrmse(predicted.reshape(n, nv), tau)
    return Fit(list(joint_names), base, values, std, standard, sigma, nrmse, realizable, cuts, n, coulomb_speed)


def torque_nrmse(predicted, measured) -> np.ndarray:
    """Per joint: RMS(predicted - measured) / RMS(measured), shape (nv,) [1] (inf for a joint whose
    measured torque is zero)."""
    predicted, measured = np.asarray(predicted, float), np.asarray(measured, float)
    err = np.sqrt(np.mean((predicted - measured) ** 2, axis=0))
    rms = np.sqrt(np.mean(measured ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(rms > 0, err / rms, np.inf)


def predict(model, standard, q, v, a, coulomb_speed: float) -> np.ndarray:
    """tau = Y phi [N m] of standard parameters at samples (n, nv), shape (n, nv)."""
    q = np.atleast_2d(np.asarray(q, float))
    return (stacked(model, q, v, a, coulomb_speed) @ np.asarray(standard, float)).reshape(q.shape)

