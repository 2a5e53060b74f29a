"""The Eq. 22 problem: simulations at the samples, residuals, their Jacobians, the NLP.

``build_problem`` turns prepared runs (runs.py) and the free parameters into a frozen
:class:`Problem`. Both solvers read it: the trust region (``objective_residuals``,
``objective_jacobian``, ``c``, ``kind``) and Ipopt (``x``, ``f``, ``g`` and their
bounds); the intervals and the score tests read ``speed_jacobian``. The notation is
that of fit.py: lambda = scale * theta, r = v_meas - v_sim(lambda).

Two routes to the same numbers (``route``):

- "compiled" (default when the compiled model has sensitivities for every free
  parameter): residuals from ``werofi_simulate``, Jacobians from the compiled forward
  sensitivities ``werofi_simulate_sens`` (sensitivities.py), K = 8 directions per pass.
  Ipopt sees them through a CasADi Callback whose Jacobian is that one.
- "casadi": the residuals as an MX graph (``rk4`` mapaccum, sampled by a sparse
  matrix, ``marker`` mapped at the samples, the speed estimator as a sparse matrix),
  differentiated by CasADi with the generated ``fwd8_rk4``: one call per step through
  CasADi's virtual machine, about 13 residual evaluations per Jacobian. Kept as the
  reference the compiled route is checked against.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from werofi_cg.identify import sensitivities
from werofi_cg.identify.options import Objective
from werofi_cg.identify.runs import Setup
from werofi_cg.identify.sensitivities import CompiledResiduals, NumpyFunction
from werofi_cg.model.compiled import CompiledModel

SPEED_EPS = sensitivities.SPEED_EPS  # m/s: keeps d|v|/dv finite for a fish at rest
THREADS = sensitivities.THREADS  # the machines this runs on have two cores

Route = Literal["compiled", "casadi"]
#: The route ``build_problem`` takes unless told (module docstring); "compiled" falls back
#: to "casadi" for a model without sensitivities for every free parameter.
ROUTE: Route = "compiled"


@dataclass(frozen=True)
class Problem:
    """One identification problem, fixed once the runs and free parameters are known.

    Attributes
    ----------
    names : free parameter names, the order of theta.
    scale : (n,) lambda = scale * theta.
    theta0, lower, upper : (n,) start and bounds of theta.
    residuals : Function theta -> r, the speed residuals (n_res,); a CasADi Function
        (numbers or MX), differentiable.
    speed_jacobian : theta -> (dr/dtheta (n_res, n), r).
    weights : (n_res,) trapezoid weights w_ej [s] of the speed residuals.
    kind : "l1" or "lsq", the trust region's objective sum c |rho| or sum c rho^2.
    objective_residuals : theta -> rho, the objective's residuals (speeds, or
        marker positions for "lsq-position").
    objective_jacobian : theta -> (drho/dtheta, rho).
    c : weights of rho in the objective, normalised by the total time.
    x, f, g : Ipopt's decision vector, objective and constraints (module fit.py).
    lbx, ubx, lbg, ubg : their bounds.
    gauss_newton : Function x -> the Gauss-Newton Hessian of f (zero for "l1").
    obj_scale : objective scaling for Ipopt (1 / mean speed, or its square).
    route : "compiled" or "casadi" (module docstring).
    evaluator : the compiled route's CompiledResiduals (its counts of evaluations), else None.
    """

    names: tuple[str, ...]
    scale: np.ndarray
    theta0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    residuals: ca.Function
    speed_jacobian: Callable[[np.ndarray], tuple]
    weights: np.ndarray
    kind: Literal["l1", "lsq"]
    objective_residuals: Callable[[np.ndarray], object]
    objective_jacobian: Callable[[np.ndarray], tuple]
    c: np.ndarray
    x: ca.MX
    f: ca.MX
    g: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    gauss_newton: ca.Function
    obj_scale: float
    route: Route = "casadi"
    evaluator: CompiledResiduals | None = None

    @property
    def n_res(self) -> int:
        return int(self.weights.size)

    def theta(self, values: dict[str, float]) -> np.ndarray:
        """theta of parameter values by name (0 for a name not given)."""
        return np.array([values.get(n, 0.0) for n in self.names]) / self.scale


def _group_key(s: Setup) -> tuple:
    """Experiments with the same sample times share one mapped (parallel) simulation."""
    var = np.asarray(s.speed_noise_var, dtype=float).tobytes()
    return (s.n_steps, s.step, s.sample.shape, s.velocity is None, s.t.tobytes(), s.experiment.t0_s, var)


def _simulator(model: CompiledModel, s: Setup, idx: list[int]) -> ca.Function:
    """(lam, x0, p) -> (speed, positions) at the samples of experiments shaped like ``s``."""
    lam = ca.MX.sym("lam", len(idx))
    x0 = ca.MX.sym("x0", s.x0.size)
    p_in = ca.MX.sym("p", s.p.size)
    where = {i: k for k, i in enumerate(idx)}
    p = ca.vertcat(*[lam[where[i]] if i in where else p_in[i] for i in range(s.p.size)])
    traj = model.function("rk4").mapaccum(s.n_steps)(x0, p, s.step)
    states = ca.horzcat(x0, traj)  # 14 x (n_steps + 1)
    at = ca.mtimes(states, ca.DM(s.sample.T.tocsc()))  # 14 x n_samples
    n = s.sample.shape[0]
    pos, _, speed = model.function("marker").map(n)(at, p)
    if s.velocity is None:
        v = speed.T
    else:
        d = ca.DM(s.velocity.T.tocsc())
        vx, vy = ca.mtimes(pos[0, :], d), ca.mtimes(pos[1, :], d)
        v = ca.sqrt(vx**2 + vy**2 + SPEED_EPS**2 + ca.DM(np.broadcast_to(s.speed_noise_var, (n,))).T).T
    return ca.Function("experiment", [lam, x0, p_in], [v, ca.vec(pos.T)], ["lam", "x0", "p"], ["v", "pos"])


def simulated_all(model: CompiledModel, setups: list[Setup], lam: ca.MX, names: list[str]) -> list[tuple[ca.MX, ca.MX]]:
    """Simulated speed (n_j,) and positions (n_j, 2) of every experiment, as MX in ``lam``.

    Experiments sampled alike are evaluated by one ``map`` over two threads.
    """
    idx = [model.index(n) for n in names]
    groups: dict[tuple, list[int]] = {}
    for k, s in enumerate(setups):
        groups.setdefault(_group_key(s), []).append(k)
    out: list = [None] * len(setups)
    for members in groups.values():
        first = setups[members[0]]
        f = _simulator(model, first, idx)
        if len(members) > 1:
            f = f.map(len(members), "thread", THREADS)
        x0 = ca.DM(np.column_stack([setups[k].x0 for k in members]))
        p = ca.DM(np.column_stack([setups[k].p for k in members]))
        v, pos = f(lam, x0, p)
        n = first.sample.shape[0]
        for col, k in enumerate(members):
            out[k] = (v[:, col], ca.reshape(pos[:, col], n, 2))
    return out


def _l1_nlp(theta: ca.MX, r: ca.MX, w: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple:
    """Eq. 22 for Ipopt: e = r(theta) once (the Jacobian through the simulation is taken once),
    then the linear constraints -s <= e <= s; the objective sum w s / T."""
    n_res = r.shape[0]
    e, slack = ca.MX.sym("e", n_res), ca.MX.sym("slack", n_res)
    x = ca.vertcat(theta, e, slack)
    f = ca.dot(ca.DM(w), slack) / w.sum()
    g = ca.vertcat(r - e, e - slack, e + slack)
    lbg = np.concatenate([np.zeros(n_res), np.full(n_res, -np.inf), np.zeros(n_res)])
    ubg = np.concatenate([np.zeros(n_res), np.zeros(n_res), np.full(n_res, np.inf)])
    lbx = np.concatenate([lb, np.full(n_res, -np.inf), np.zeros(n_res)])
    ubx = np.concatenate([ub, np.full(2 * n_res, np.inf)])
    return x, f, g, lbx, ubx, lbg, ubg, ca.MX(x.shape[0], x.shape[0])


@dataclass(frozen=True)
class _Residuals:
    """What a route gives build_problem, all in theta: the speed residuals r and the
    objective's residuals rho as MX (Ipopt's NLP), and the callables of Problem."""

    r: ca.MX
    rho: ca.MX
    residuals: ca.Function
    speed_jacobian: Callable[[np.ndarray], tuple]
    objective_residuals: Callable[[np.ndarray], object]
    objective_jacobian: Callable[[np.ndarray], tuple]
    evaluator: CompiledResiduals | None = None


def _casadi_route(
    model: CompiledModel, setups: list[Setup], names: list[str], theta: ca.MX, scale: np.ndarray, pos: bool
) -> _Residuals:
    """The residuals as one MX graph, differentiated by CasADi (module docstring)."""
    lam = theta * ca.DM(scale)
    res, pos_res = [], []
    for s, (v_sim, p_sim) in zip(setups, simulated_all(model, setups, lam, names)):
        res.append(ca.DM(s.v_meas) - v_sim)
        meas = np.column_stack([s.experiment.x, s.experiment.y])
        pos_res.append(ca.vec(ca.DM(meas) - p_sim))
    r = ca.vertcat(*res)
    residuals = ca.Function("residuals", [theta], [r])
    rho = ca.vertcat(*pos_res) if pos else r
    speed_jacobian = ca.Function("residual_jacobian", [theta], [ca.jacobian(r, theta), r])
    if not pos:
        return _Residuals(r, r, residuals, speed_jacobian, residuals, speed_jacobian)
    objective_jacobian = ca.Function("objective_jacobian", [theta], [ca.jacobian(rho, theta), rho])
    return _Residuals(
        r, rho, residuals, speed_jacobian, ca.Function("position_residuals", [theta], [rho]), objective_jacobian
    )


def _compiled_route(
    model: CompiledModel, setups: list[Setup], names: list[str], theta: ca.MX, scale: np.ndarray, pos: bool
) -> _Residuals:
    """Residuals from werofi_simulate, Jacobians from werofi_simulate_sens (sensitivities.py)."""
    ev = CompiledResiduals(model, setups, names, scale)
    v_meas = np.concatenate([s.v_meas for s in setups])
    # ca.vec of the (n, 2) positions: all x, then all y, per experiment.
    p_meas = np.concatenate([np.concatenate([s.experiment.x, s.experiment.y]) for s in setups])

    def speed_res(th: np.ndarray) -> np.ndarray:
        return v_meas - np.concatenate(ev.evaluate(th).v)

    def speed_jac(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e = ev.jacobian(th)
        return -np.vstack(e.dv), v_meas - np.concatenate(e.v)

    def pos_res(th: np.ndarray) -> np.ndarray:
        return p_meas - np.concatenate([q.T.ravel() for q in ev.evaluate(th).pos])

    def pos_jac(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e = ev.jacobian(th)
        jac = -np.vstack([np.vstack([d[:, 0, :], d[:, 1, :]]) for d in e.dpos])
        return jac, p_meas - np.concatenate([q.T.ravel() for q in e.pos])

    n = len(names)
    residuals = NumpyFunction("residuals", n, v_meas.size, speed_res, lambda th: speed_jac(th)[0])
    r = residuals(theta)
    if not pos:
        return _Residuals(r, r, residuals, speed_jac, speed_res, speed_jac, ev)
    position = NumpyFunction("position_residuals", n, p_meas.size, pos_res, lambda th: pos_jac(th)[0])
    ev.keep_alive.append(position)  # the MX graph needs the Python object of a Callback alive
    return _Residuals(r, position(theta), residuals, speed_jac, pos_res, pos_jac, ev)


def build_problem(
    model: CompiledModel,
    setups: list[Setup],
    names: list[str],
    scale: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    start: np.ndarray,
    objective: Objective,
    route: Route | None = None,
) -> Problem:
    """The problem of fitting ``names`` (bounds and start in parameter units) on ``setups``.

    ``route``: how residuals and Jacobians are computed (module docstring; default ROUTE).

    Over 60 lines: the residual, Jacobian and NLP of one problem are built together so that they share one graph.
    """
    route = route or ROUTE
    if route == "compiled" and not sensitivities.supported(model, names):
        route = "casadi"
    theta = ca.MX.sym("theta", len(names))
    pos = objective == "lsq-position"
    build = _compiled_route if route == "compiled" else _casadi_route
    res = build(model, setups, names, theta, scale, pos)
    r, res_vec = res.r, res.rho
    weights = [s.weights for s in setups]
    w = np.concatenate(weights)
    total_t = w.sum()
    lb, ub, x0 = lower / scale, upper / scale, start / scale
    # The objective's time weights (speeds, or both coordinates of the marker positions).
    w_vec = np.concatenate([np.concatenate([ws, ws]) for ws in weights]) if pos else w
    if objective == "l1":
        x, f, g, lbx, ubx, lbg, ubg, gn_expr = _l1_nlp(theta, r, w, lb, ub)
    else:
        res_jac = ca.jacobian(res_vec, theta)
        x, f, g = theta, ca.dot(ca.DM(w_vec), res_vec**2) / total_t, ca.MX(0, 1)
        lbg = ubg = np.zeros(0)
        lbx, ubx = lb, ub
        gn_expr = 2 * ca.mtimes(res_jac.T, ca.mtimes(ca.diag(ca.DM(w_vec)), res_jac)) / total_t
    v_all = np.concatenate([s.v_meas for s in setups])
    mean_v = float(np.sum(w * v_all) / total_t)
    obj_scale = 1 / max(mean_v, 1e-6) if objective == "l1" else 1 / max(mean_v**2, 1e-12)
    if pos:
        obj_scale = 1 / max(float(np.mean([np.ptp(s.experiment.x) ** 2 for s in setups])), 1e-12)
    return Problem(
        names=tuple(names),
        scale=scale,
        theta0=x0,
        lower=lb,
        upper=ub,
        residuals=res.residuals,
        speed_jacobian=res.speed_jacobian,
        weights=w,
        kind="l1" if objective == "l1" else "lsq",
        objective_residuals=res.objective_residuals,
        objective_jacobian=res.objective_jacobian,
        c=w_vec / total_t,
        x=x,
        f=f,
        g=g,
        lbx=lbx,
        ubx=ubx,
        lbg=lbg,
        ubg=ubg,
        gauss_newton=ca.Function("gauss_newton", [x], [gn_expr]),
        obj_scale=obj_scale,
        route=route,
        evaluator=res.evaluator,
    )
