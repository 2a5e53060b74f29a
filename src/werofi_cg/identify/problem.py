"""The Eq. 22 problem as CasADi expressions: simulations at the samples, residuals, NLP.

``build_problem`` turns prepared runs (runs.py) and the free parameters into a frozen
:class:`Problem`. Both solvers read it: the trust region (``residuals``, ``jacobian``,
``c``, ``kind``) and Ipopt (``x``, ``f``, ``g`` and their bounds). The notation is
that of fit.py: lambda = scale * theta, r = v_meas - v_sim(lambda).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from werofi_cg.identify.options import Objective
from werofi_cg.identify.runs import Setup
from werofi_cg.model.compiled import CompiledModel

SPEED_EPS = 1e-9  # m/s: keeps d|v|/dv finite for a fish at rest
THREADS = 2  # the machines this runs on have two cores


@dataclass(frozen=True)
class Problem:
    """One identification problem, fixed once the runs and free parameters are known.

    Attributes
    ----------
    names : free parameter names, the order of theta.
    scale : (n,) lambda = scale * theta.
    theta0, lower, upper : (n,) start and bounds of theta.
    residuals : Function theta -> r, the speed residuals (n_res,).
    speed_jacobian : Function theta -> (dr/dtheta (n_res, n), r).
    weights : (n_res,) trapezoid weights w_ej [s] of the speed residuals.
    kind : "l1" or "lsq", the trust region's objective sum c |rho| or sum c rho^2.
    objective_residuals : Function theta -> rho, the objective's residuals (speeds, or
        marker positions for "lsq-position").
    objective_jacobian : Function theta -> (drho/dtheta, rho).
    c : weights of rho in the objective, normalised by the total time.
    x, f, g : Ipopt's decision vector, objective and constraints (module fit.py).
    lbx, ubx, lbg, ubg : their bounds.
    gauss_newton : Function x -> the Gauss-Newton Hessian of f (zero for "l1").
    obj_scale : objective scaling for Ipopt (1 / mean speed, or its square).
    """

    names: tuple[str, ...]
    scale: np.ndarray
    theta0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    residuals: ca.Function
    speed_jacobian: ca.Function
    weights: np.ndarray
    kind: Literal["l1", "lsq"]
    objective_residuals: ca.Function
    objective_jacobian: ca.Function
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

    @property
    def n_res(self) -> int:
        return int(self.weights.size)

    def theta(self, values: dict[str, float]) -> np.ndarray:
        """theta of parameter values by name (0 for a name not given)."""
        return np.array([values.get(n, 0.0) for n in self.names]) / self.scale


def _group_key(s: Setup) -> tuple:
    """Experiments with the same sample times share one mapped (parallel) simulation."""
    return (s.n_steps, s.step, s.sample.shape, s.velocity is None, s.t.tobytes(), s.experiment.t0_s)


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
        v = ca.sqrt(vx**2 + vy**2 + SPEED_EPS**2).T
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


def build_problem(
    model: CompiledModel,
    setups: list[Setup],
    names: list[str],
    scale: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    start: np.ndarray,
    objective: Objective,
) -> Problem:
    """The problem of fitting ``names`` (bounds and start in parameter units) on ``setups``."""
    theta = ca.MX.sym("theta", len(names))
    lam = theta * ca.DM(scale)
    res, weights, pos_res = [], [], []
    for s, (v_sim, p_sim) in zip(setups, simulated_all(model, setups, lam, names)):
        res.append(ca.DM(s.v_meas) - v_sim)
        weights.append(s.weights)
        meas = np.column_stack([s.experiment.x, s.experiment.y])
        pos_res.append(ca.vec(ca.DM(meas) - p_sim))
    r = ca.vertcat(*res)
    w = np.concatenate(weights)
    total_t = w.sum()
    residuals = ca.Function("residuals", [theta], [r])
    lb, ub, x0 = lower / scale, upper / scale, start / scale
    # The objective's residual vector (speeds, or marker positions) and its time weights.
    pos = objective == "lsq-position"
    res_vec = ca.vertcat(*pos_res) if pos else r
    w_vec = np.concatenate([np.concatenate([ws, ws]) for ws in weights]) if pos else w
    res_jac = ca.jacobian(res_vec, theta)
    speed_jacobian = ca.Function("residual_jacobian", [theta], [ca.jacobian(r, theta) if pos else res_jac, r])
    if objective == "l1":
        x, f, g, lbx, ubx, lbg, ubg, gn_expr = _l1_nlp(theta, r, w, lb, ub)
    else:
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
        residuals=residuals,
        speed_jacobian=speed_jacobian,
        weights=w,
        kind="l1" if objective == "l1" else "lsq",
        objective_residuals=ca.Function("position_residuals", [theta], [res_vec]) if pos else residuals,
        objective_jacobian=ca.Function("objective_jacobian", [theta], [res_jac, res_vec]) if pos else speed_jacobian,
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
    )
