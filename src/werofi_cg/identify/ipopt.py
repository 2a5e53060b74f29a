"""Eq. 22 by Ipopt (``--solver ipopt``): the whole NLP of problem.py, slacks and all.

Ipopt's Hessian (``hessian``): "auto" solves with the limited-memory approximation
(robust from far away and when the model is wrong), then polishes with a Gauss-Newton
Hessian (``hess_lag``), which settles the poorly determined directions that
limited-memory creeps along; the polish is kept only if it converges to an objective no
worse.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from werofi_cg.identify.options import Hessian
from werofi_cg.identify.problem import Problem

POLISH_ITER = 60


@dataclass(frozen=True)
class IpoptSettings:
    """What the caller chooses: tolerances, iterations, Ipopt's print level and raw options."""

    tol: float = 1e-9
    max_iter: int = 200
    print_level: int = 0  # 5: Ipopt's own iteration table
    options: tuple[tuple[str, object], ...] = ()  # passed to Ipopt as ipopt.<name>
    verbose: bool = True


class _Progress(ca.Callback):
    """Ipopt iteration callback: one line per iteration on stderr."""

    def __init__(self, nx: int, ng: int, label: str) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.label, self.iter, self.t0 = nx, ng, label, 0, time.perf_counter()
        self.construct("progress", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        self.iter += 1
        sys.stderr.write(
            f"\r  {self.label} iteration {self.iter:3d}  objective {float(arg[1]):.6g}  "
            f"({time.perf_counter() - self.t0:.1f} s)"
        )
        sys.stderr.flush()
        return [0]


def _hessian(prob: Problem) -> ca.Function:
    """Gauss-Newton Hessian of the Lagrangian (upper triangle), Ipopt's ``hess_lag``.

    lsq: lam_f * 2 J^T W J / T. l1: zero, the residuals' curvature dropped; the
    barrier on the slacks then gives the theta block the curvature J^T Sigma J,
    a Gauss-Newton step for Eq. 22. Exact second derivatives through the simulation
    would cost more than they save.
    """
    x = prob.x
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", prob.g.shape[0])
    p = ca.MX.sym("p", 0)
    hess = lam_f * prob.gauss_newton(x)
    return ca.Function(
        "hess_lag", [x, p, lam_f, lam_g], [ca.triu(hess)], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
    )


def solve(
    prob: Problem,
    theta0: np.ndarray,
    label: str,
    hessian: Hessian,
    max_iter: int,
    settings: IpoptSettings,
    obj_change: float = 1e-9,
) -> tuple[np.ndarray, dict, float]:
    """One Ipopt solve from ``theta0``: (theta, Ipopt's stats, objective)."""
    opts = {
        "ipopt.print_level": settings.print_level,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.tol": settings.tol,
        # Stop once the objective changes by < obj_change relative for 5 steps: poorly
        # determined directions are then the data's limit, not the solver's.
        "ipopt.acceptable_tol": 1e-4,
        "ipopt.acceptable_iter": 5,
        "ipopt.acceptable_obj_change_tol": obj_change,
        # Eq. 22 in units of the mean measured speed: tolerances become relative.
        "ipopt.obj_scaling_factor": prob.obj_scale,
    }
    if hessian == "gauss-newton":
        opts["hess_lag"] = _hessian(prob)
    else:
        opts["ipopt.hessian_approximation"] = "limited-memory"
    opts.update({f"ipopt.{k}": v for k, v in settings.options})
    if settings.verbose:
        opts["iteration_callback"] = _Progress(prob.x.shape[0], prob.g.shape[0], label)
    solver = ca.nlpsol("identify", "ipopt", {"x": prob.x, "f": prob.f, "g": prob.g}, opts)
    x0 = theta0
    if prob.kind == "l1":
        r0 = np.asarray(prob.residuals(theta0)).ravel()
        x0 = np.concatenate([theta0, r0, np.abs(r0) + 1e-4])
    sol = solver(x0=x0, lbx=prob.lbx, ubx=prob.ubx, lbg=prob.lbg, ubg=prob.ubg)
    if settings.verbose:
        sys.stderr.write("\n")
    theta = np.asarray(sol["x"]).ravel()[: len(theta0)]
    return theta, solver.stats(), float(sol["f"])


def solve_auto(
    prob: Problem, theta0: np.ndarray, label: str, hessian: Hessian, settings: IpoptSettings
) -> tuple[np.ndarray, dict, float]:
    """``hessian`` "auto": limited-memory, then the Gauss-Newton polish (module docstring)."""
    if hessian != "auto":
        return solve(prob, theta0, label, hessian, settings.max_iter, settings)
    theta, stats, fval = solve(prob, theta0, label, "limited-memory", settings.max_iter, settings, 1e-6)
    if not np.all(np.isfinite(theta)):
        return theta, stats, fval
    # Polish even when limited-memory ran out of iterations: it creeps, it does not diverge.
    theta2, stats2, fval2 = solve(prob, theta, label + " (Gauss-Newton polish)", "gauss-newton", POLISH_ITER, settings)
    if stats2["success"] and (not stats["success"] or fval2 <= fval * (1 + 1e-9)):
        stats2 = dict(stats2) | {"iter_count": stats["iter_count"] + stats2["iter_count"]}
        return theta2, stats2, fval2
    return theta, stats, fval
