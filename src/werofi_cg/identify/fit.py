"""Identification of the model's parameters from measured swims: Eq. 22.

Notation
--------
    lambda      the free parameters (names in ``free``), lambda_k = scale_k * theta_k
    theta       the decision variables, O(1) by construction (scale_k: the parameter's
                natural size, Table III's start or an effect's typical value; else half
                the bound range)
    e, j        experiment e, sample j at time t_ej, trapezoid weight w_ej [s]
    r_ej        v_meas_ej - v_sim_ej(lambda), speeds as DATA.md says: both estimated
                by the same linear estimator from positions, or (when the CSV has a
                speed column) the measured one against the model's own speed

Objectives (``objective``):

    "l1"            Eq. 22:  sum_e sum_j w_ej |r_ej|   (default)
    "lsq"           sum_e sum_j w_ej r_ej^2
    "lsq-position"  sum_e sum_j w_ej |p_meas_ej - p_sim_ej|^2   (marker positions)

Simulations run through the compiled RK4 (``rk4`` external, mapaccum over the
steps); CasADi differentiates through it with the generated forward/adjoint
derivatives.

Solvers (``solver``): "trust-region" (default, trust_region.py) takes one simulation
Jacobian per step and solves the linearised objective exactly. "ipopt" solves the
whole NLP; the L1 objective is not smooth, so Ipopt sees it with a slack per sample,

    min  sum w_ej s_ej   s.t.  e_ej = r_ej(lambda),  -s_ej <= e_ej <= s_ej,

the exact reformulation (at the optimum s = |r|); the copy e keeps the residuals,
and so their Jacobian through the simulation, once in the constraints. The decision
vector is ``[theta_1 .. theta_n, e_11 .. e_EN, s_11 .. s_EN]``. Ipopt's Hessian
(``hessian``): "auto" solves with the limited-memory approximation (robust from far
away and when the model is wrong), then polishes with a Gauss-Newton Hessian
(``_hessian``), which settles the poorly determined directions that limited-memory
creeps along.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.identify import trust_region
from werofi_cg.identify.runs import Setup, setup
from werofi_cg.measurements.dataset import Dataset
from werofi_cg.model.compiled import CompiledModel, compiled

Objective = Literal["l1", "lsq", "lsq-position"]
OBJECTIVES = ("l1", "lsq", "lsq-position")
SOLVERS = ("trust-region", "ipopt")
BASELINE = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s")
SPEED_EPS = 1e-9  # m/s: keeps d|v|/dv finite for a fish at rest
THREADS = 2  # the machines this runs on have two cores
POLISH_ITER = 60
IPOPT_PRINT = int(os.environ.get("WEROFI_IPOPT_PRINT", "0"))  # 5: Ipopt's own iteration table


class FitError(RuntimeError):
    """The solver did not converge: the message says why."""


@dataclass(frozen=True)
class Bounds:
    lower: float
    upper: float
    start: float
    nominal: float = 0.0  # the parameter's natural size: Table III's start, or an effect's typical value

    @property
    def scale(self) -> float:
        """lambda = scale * theta. From the parameter's natural size, not from the start: a start on a
        tiny lower bound (a previous fit's) would make theta steps of O(1) meaningless."""
        if self.nominal != 0.0:
            return abs(self.nominal)
        span = self.upper - self.lower
        return span / 2 if math.isfinite(span) and span > 0 else 1.0


def free_bounds(
    model: CompiledModel,
    free: list[str],
    fix: dict[str, float],
    bounds: dict[str, tuple[float, float]],
    start: dict[str, float],
) -> dict[str, Bounds]:
    """Bounds and start of every free parameter, validated (names, start inside bounds)."""
    out = {}
    for name in free:
        info = model.param_info.get(name)
        if info is None:
            raise UsageError(f"--free {name}: unknown parameter; known: {', '.join(model.param_names)}")
        if info.group not in ("hydro", "effect"):
            raise UsageError(f"--free {name}: only hydrodynamic and effect parameters can be identified")
        lo, hi = bounds.get(name, (info.lower, info.upper))
        s = start.get(name, info.start if info.start is not None else info.default)
        if not lo < hi:
            raise UsageError(f"--bounds {name}: lower {lo:g} must be below upper {hi:g}")
        if not lo <= s <= hi:
            raise UsageError(f"--start {name}={s:g} is outside its bounds [{lo:g}, {hi:g}]")
        nominal = info.start if info.start else (info.typical or 0.0)
        out[name] = Bounds(float(lo), float(hi), float(s), float(nominal))
    for name in fix:
        if name in out:
            raise UsageError(f"--fix {name}: the parameter is also free")
    return out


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


@dataclass
class Identification:
    """Fit the free parameters to a data set (Eq. 22); results end in ``_``.

    Parameters
    ----------
    free : names identified; default the eight of MODEL.md Sec. 4 plus ``extra_free``.
    extra_free : effect parameters freed in addition (``--free``).
    fix : parameters held at a value (``--fix NAME=VALUE``), removed from ``free``.
    objective : "l1" (Eq. 22), "lsq" (speed) or "lsq-position".
    step : RK4 step [s]. multistart : extra random starts (seeded).
    """

    extra_free: list[str] = field(default_factory=list)
    fix: dict[str, float] = field(default_factory=dict)
    objective: Objective = "l1"
    step: float = 1 / 300
    multistart: int = 0
    seed: int = 0
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    start: dict[str, float] = field(default_factory=dict)
    base: dict[str, float] = field(default_factory=dict)  # other parameter values by name
    max_iter: int = 200
    solver: Literal["trust-region", "ipopt"] = "trust-region"
    hessian: Literal["auto", "gauss-newton", "limited-memory"] = "auto"  # Ipopt only
    tol: float = 1e-9
    verbose: bool = True

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise UsageError(f"--objective {self.objective}: expected one of {', '.join(OBJECTIVES)}")
        if self.solver not in SOLVERS:
            raise UsageError(f"--solver {self.solver}: expected one of {', '.join(SOLVERS)}")
        if not (self.step > 0 and math.isfinite(self.step)):
            raise UsageError(f"--step must be a positive number, got {self.step!r}")

    @property
    def free(self) -> list[str]:
        names = [n for n in BASELINE if n not in self.fix]
        names += [n for n in self.extra_free if n not in names and n not in self.fix]
        return names

    # ------------------------------------------------------------------ problem
    @staticmethod
    def _group_key(s: Setup) -> tuple:
        """Experiments with the same sample times share one mapped (parallel) simulation."""
        return (s.n_steps, s.step, s.sample.shape, s.velocity is None, s.t.tobytes(), s.experiment.t0_s)

    def _simulator(self, model: CompiledModel, s: Setup, idx: list[int]) -> ca.Function:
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

    def _simulated_all(
        self, model: CompiledModel, setups: list[Setup], lam: ca.MX, idx: list[int]
    ) -> list[tuple[ca.MX, ca.MX]]:
        """Simulated speed (n_j,) and positions (n_j, 2) of every experiment, as MX in ``lam``.

        Experiments sampled alike are evaluated by one ``map`` over two threads.
        """
        groups: dict[tuple, list[int]] = {}
        for k, s in enumerate(setups):
            groups.setdefault(self._group_key(s), []).append(k)
        out: list = [None] * len(setups)
        for members in groups.values():
            first = setups[members[0]]
            f = self._simulator(model, first, idx)
            if len(members) > 1:
                f = f.map(len(members), "thread", THREADS)
            x0 = ca.DM(np.column_stack([setups[k].x0 for k in members]))
            p = ca.DM(np.column_stack([setups[k].p for k in members]))
            v, pos = f(lam, x0, p)
            n = first.sample.shape[0]
            for col, k in enumerate(members):
                out[k] = (v[:, col], ca.reshape(pos[:, col], n, 2))
        return out

    def build(self, model: CompiledModel, setups: list[Setup]) -> dict:
        names = self.free
        info = free_bounds(model, names, self.fix, self.bounds, self.start)
        scale = np.array([info[n].scale for n in names])
        idx = [model.index(n) for n in names]
        theta = ca.MX.sym("theta", len(names))
        lam = theta * ca.DM(scale)
        res, weights, pos_res = [], [], []
        for s, (v_sim, p_sim) in zip(setups, self._simulated_all(model, setups, lam, idx)):
            res.append(ca.DM(s.v_meas) - v_sim)
            weights.append(s.weights)
            meas = np.column_stack([s.experiment.x, s.experiment.y])
            pos_res.append(ca.vec(ca.DM(meas) - p_sim))
        r = ca.vertcat(*res)
        w = np.concatenate(weights)
        total_t = w.sum()
        residuals = ca.Function("residuals", [theta], [r])
        lb = np.array([info[n].lower for n in names]) / scale
        ub = np.array([info[n].upper for n in names]) / scale
        x0 = np.array([info[n].start for n in names]) / scale
        # The objective's residual vector (speeds, or marker positions) and its time weights.
        pos = self.objective == "lsq-position"
        res_vec = ca.vertcat(*pos_res) if pos else r
        w_vec = np.concatenate([np.concatenate([ws, ws]) for ws in weights]) if pos else w
        res_jac = ca.jacobian(res_vec, theta)
        speed_jacobian = ca.Function("residual_jacobian", [theta], [ca.jacobian(r, theta) if pos else res_jac, r])
        if self.objective == "l1":
            # e = r(theta) once (so the Jacobian through the simulation is taken once), then the
            # linear constraints -s <= e <= s.
            n_res = r.shape[0]
            e, slack = ca.MX.sym("e", n_res), ca.MX.sym("slack", n_res)
            x = ca.vertcat(theta, e, slack)
            f = ca.dot(ca.DM(w), slack) / total_t
            g = ca.vertcat(r - e, e - slack, e + slack)
            lbg = np.concatenate([np.zeros(n_res), np.full(n_res, -np.inf), np.zeros(n_res)])
            ubg = np.concatenate([np.zeros(n_res), np.zeros(n_res), np.full(n_res, np.inf)])
            lbx = np.concatenate([lb, np.full(n_res, -np.inf), np.zeros(n_res)])
            ubx = np.concatenate([ub, np.full(2 * n_res, np.inf)])
            gn_expr = ca.MX(x.shape[0], x.shape[0])
        else:
            x = theta
            f = ca.dot(ca.DM(w_vec), res_vec**2) / total_t
            g = ca.MX(0, 1)
            lbg = ubg = np.zeros(0)
            lbx, ubx = lb, ub
            gn_expr = 2 * ca.mtimes(res_jac.T, ca.mtimes(ca.diag(ca.DM(w_vec)), res_jac)) / total_t
        gn = ca.Function("gauss_newton", [x], [gn_expr])
        # The trust-region solver's view: one residual vector, its weights and its Jacobian.
        tr = {
            "kind": "l1" if self.objective == "l1" else "lsq",
            "c": w_vec / total_t,
            "residuals": ca.Function("position_residuals", [theta], [res_vec]) if pos else residuals,
            "jacobian": ca.Function("objective_jacobian", [theta], [res_jac, res_vec]) if pos else speed_jacobian,
        }
        v_all = np.concatenate([s.v_meas for s in setups])
        mean_v = float(np.sum(w * v_all) / total_t)
        obj_scale = 1 / max(mean_v, 1e-6) if self.objective == "l1" else 1 / max(mean_v**2, 1e-12)
        if self.objective == "lsq-position":
            obj_scale = 1 / max(float(np.mean([np.ptp(s.experiment.x) ** 2 for s in setups])), 1e-12)
        return {
            "names": names,
            "scale": scale,
            "x": x,
            "f": f,
            "g": g,
            "gn": gn,
            "obj_scale": obj_scale,
            "lbx": lbx,
            "ubx": ubx,
            "lbg": lbg,
            "ubg": ubg,
            "theta0": x0,
            "residuals": residuals,
            "n_res": r.shape[0],
            "w": w,
            "tr": tr,
            "speed_jacobian": speed_jacobian,
        }

    def _hessian(self, prob: dict) -> ca.Function:
        """Gauss-Newton Hessian of the Lagrangian (upper triangle), Ipopt's ``hess_lag``.

        lsq: lam_f * 2 J^T W J / T. l1: zero, the residuals' curvature dropped; the
        barrier on the slacks then gives the theta block the curvature J^T Sigma J,
        a Gauss-Newton step for Eq. 22. Exact second derivatives through the simulation
        would cost more than they save.
        """
        x = prob["x"]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", prob["g"].shape[0])
        p = ca.MX.sym("p", 0)
        hess = lam_f * prob["gn"](x)
        return ca.Function(
            "hess_lag", [x, p, lam_f, lam_g], [ca.triu(hess)], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
        )

    def _solve(
        self, prob: dict, theta0: np.ndarray, label: str, hessian: str, max_iter: int, obj_change: float = 1e-9
    ) -> tuple[np.ndarray, dict, float]:
        opts = {
            "ipopt.print_level": IPOPT_PRINT,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter,
            "ipopt.tol": self.tol,
            # Stop once the objective changes by < obj_change relative for 5 steps: poorly
            # determined directions are then the data's limit, not the solver's.
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_iter": 5,
            "ipopt.acceptable_obj_change_tol": obj_change,
            # Eq. 22 in units of the mean measured speed: tolerances become relative.
            "ipopt.obj_scaling_factor": prob["obj_scale"],
        }
        if hessian == "gauss-newton":
            opts["hess_lag"] = self._hessian(prob)
        else:
            opts["ipopt.hessian_approximation"] = "limited-memory"
        opts.update({f"ipopt.{k}": v for k, v in json.loads(os.environ.get("WEROFI_IPOPT_OPTS", "{}")).items()})
        nx, ng = prob["x"].shape[0], prob["g"].shape[0]
        if self.verbose:
            cb = _Progress(nx, ng, label)
            opts["iteration_callback"] = cb
        solver = ca.nlpsol("identify", "ipopt", {"x": prob["x"], "f": prob["f"], "g": prob["g"]}, opts)
        x0 = theta0
        if self.objective == "l1":
            r0 = np.asarray(prob["residuals"](theta0)).ravel()
            x0 = np.concatenate([theta0, r0, np.abs(r0) + 1e-4])
        sol = solver(x0=x0, lbx=prob["lbx"], ubx=prob["ubx"], lbg=prob["lbg"], ubg=prob["ubg"])
        if self.verbose:
            sys.stderr.write("\n")
        stats = solver.stats()
        theta = np.asarray(sol["x"]).ravel()[: len(theta0)]
        return theta, stats, float(sol["f"])

    def _trust_region(self, prob: dict, theta0: np.ndarray, label: str) -> tuple[np.ndarray, dict, float]:
        tr = prob["tr"]
        n = len(theta0)

        def residuals(theta: np.ndarray) -> np.ndarray:
            return np.asarray(tr["residuals"](theta)).ravel()

        def jacobian(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            jac, r = tr["jacobian"](theta)
            jac = np.asarray(jac)
            if self.objective != "lsq-position":  # the speed residuals' Jacobian: kept for _assess
                self._jac_cache = (theta.copy(), jac)
            return jac, np.asarray(r).ravel()

        res = trust_region.minimize(
            tr["kind"],
            residuals,
            jacobian,
            theta0,
            prob["lbx"][:n],
            prob["ubx"][:n],
            tr["c"],
            tol=self.tol,
            max_iter=self.max_iter,
            label=label,
            verbose=self.verbose,
        )
        stats = {
            "success": res.success,
            "return_status": res.status,
            "iter_count": res.iterations,
            "jacobians": res.jacobians,
        }
        return res.theta, stats, res.objective

    def _solve_one(self, prob: dict, theta0: np.ndarray, label: str) -> tuple[np.ndarray, dict, float]:
        """One start. "trust-region": trust_region.py. Ipopt with hessian "auto": limited-memory
        (robust far from the optimum and for a wrong model), then a Gauss-Newton polish that settles
        the poorly determined directions; the polish is kept only if it converges to an objective
        no worse."""
        if self.solver == "trust-region":
            return self._trust_region(prob, theta0, label)
        if self.hessian != "auto":
            return self._solve(prob, theta0, label, self.hessian, self.max_iter)
        theta, stats, fval = self._solve(prob, theta0, label, "limited-memory", self.max_iter, 1e-6)
        if not np.all(np.isfinite(theta)):
            return theta, stats, fval
        # Polish even when limited-memory ran out of iterations: it creeps, it does not diverge.
        theta2, stats2, fval2 = self._solve(prob, theta, label + " (Gauss-Newton polish)", "gauss-newton", POLISH_ITER)
        if stats2["success"] and (not stats["success"] or fval2 <= fval * (1 + 1e-9)):
            stats2 = dict(stats2) | {"iter_count": stats["iter_count"] + stats2["iter_count"]}
            return theta2, stats2, fval2
        return theta, stats, fval

    def check(self, model: CompiledModel | None = None) -> dict[str, Bounds]:
        """Validate names and values of free, fixed, bounded and started parameters."""
        model = model or compiled()
        for name, value in (self.fix | self.base).items():
            model.params(**{name: value})  # validates name and value
        return free_bounds(model, self.free, self.fix, self.bounds, self.start)

    def fit(self, dataset: Dataset, model: CompiledModel | None = None) -> Identification:
        """Identify the free parameters on the identify-role experiments of ``dataset``."""
        model = model or compiled()
        self._jac_cache = None
        self.check(model)
        base = dict(self.base) | dict(self.fix)
        self.setups_ = [setup(model, e, self.step, base) for e in dataset.identify]
        self.validate_setups_ = [setup(model, e, self.step, base) for e in dataset.validate]
        prob = self.build(model, self.setups_)
        names, scale = prob["names"], prob["scale"]
        starts = [prob["theta0"]]
        rng = np.random.default_rng(self.seed)
        for _ in range(self.multistart):
            lo, hi = prob["lbx"][: len(names)], prob["ubx"][: len(names)]
            lo_log, hi_log = np.log(np.maximum(lo, 1e-6 * hi)), np.log(hi)
            starts.append(np.exp(rng.uniform(lo_log, hi_log)))
        best = None
        t0 = time.perf_counter()
        for k, th0 in enumerate(starts):
            label = f"start {k + 1}/{len(starts)}" if len(starts) > 1 else self.solver
            theta, stats, fval = self._solve_one(prob, th0, label)
            if best is None or (stats["success"] and (not best[1]["success"] or fval < best[2])):
                best = (theta, stats, fval)
        theta, stats, fval = best
        self.solve_seconds_ = time.perf_counter() - t0
        self.status_ = stats["return_status"]
        self.iterations_ = int(stats["iter_count"])
        if not stats["success"]:
            raise FitError(
                f"{self.solver} did not converge: {self.status_} after {self.iterations_} iterations "
                f"(objective {fval:.6g}); try --multistart, other --start values or fewer --free"
            )
        self.names_ = names
        self.params_ = {n: float(v) for n, v in zip(names, theta * scale)}
        self.objective_value_ = fval
        self.model_ = model
        self._prob = prob
        self._assess(info=free_bounds(model, names, self.fix, self.bounds, self.start))
        return self

    def evaluate(
        self,
        dataset: Dataset,
        params: dict[str, float],
        model: CompiledModel | None = None,
    ) -> Identification:
        """Set up as after ``fit`` but at given parameter values (e.g. a fit.json), without solving."""
        model = model or compiled()
        self._jac_cache = None
        info = self.check(model)
        base = dict(self.base) | dict(self.fix)
        self.setups_ = [setup(model, e, self.step, base) for e in dataset.identify]
        self.validate_setups_ = [setup(model, e, self.step, base) for e in dataset.validate]
        prob = self.build(model, self.setups_)
        self.names_ = prob["names"]
        self.params_ = {
            n: float(min(max(params.get(n, info[n].start), info[n].lower), info[n].upper)) for n in self.names_
        }
        self.model_, self._prob = model, prob
        self.status_, self.iterations_, self.solve_seconds_ = "given", 0, 0.0
        r = self.residuals()
        self.objective_value_ = float(np.sum(prob["w"] * np.abs(r)) / prob["w"].sum())
        self._assess(info)
        return self

    def _assess(self, info: dict[str, Bounds]) -> None:
        from werofi_cg.identify.uncertainty import assess, blocks, covariance, error_percent, noise_floor

        jac = self.jacobian()
        res = self.residuals()
        groups, rates = blocks(self.setups_)
        cov = covariance(jac, res, self._prob["w"], groups, rates, self.objective == "l1")
        self.uncertainty_ = assess(self.names_, self.params_, info, cov)
        self.noise_floor_percent_, floors = noise_floor(self.setups_)
        _, val_floors = noise_floor(self.validate_setups_) if self.validate_setups_ else (None, [])
        self.experiments_ = []
        sims = self.simulated(self.setups_ + self.validate_setups_)
        for s, floor, (v, pos) in zip(self.setups_ + self.validate_setups_, floors + val_floors, sims):
            self.experiments_.append(
                {
                    "name": s.name,
                    "role": s.experiment.role,
                    "error_percent": error_percent(s, v),
                    "noise_floor_percent": floor,
                    "v_sim": v,
                    "pos_sim": pos,
                    "setup": s,
                }
            )
        ident = [e for e in self.experiments_ if e["role"] == "identify"]
        num = sum(np.sum(e["setup"].weights * np.abs(e["setup"].v_meas - e["v_sim"])) for e in ident)
        den = sum(np.sum(e["setup"].weights * e["setup"].v_meas) for e in ident)
        self.error_percent_ = float(100 * num / den)

    # ------------------------------------------------------------------ results
    def full_params(self) -> dict[str, float]:
        """Every parameter value that differs from the model defaults: fixed, base and fitted."""
        return dict(self.base) | dict(self.fix) | dict(self.params_)

    def jacobian(self) -> np.ndarray:
        """d r / d lambda at the optimum, (n_samples, n_free) (residual r = v_meas - v_sim)."""
        prob = self._prob
        th = np.array([self.params_[n] for n in self.names_]) / prob["scale"]
        cached = getattr(self, "_jac_cache", None)
        if cached is not None and cached[0].shape == th.shape and np.allclose(cached[0], th, rtol=1e-14, atol=0):
            return cached[1] / prob["scale"]  # the solver's last Jacobian was taken at the optimum
        return np.asarray(prob["speed_jacobian"](th)[0]) / prob["scale"]

    def simulated(self, setups: list[Setup]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Simulated speed (n,) and marker positions (n, 2) at the fitted parameters."""
        model, names = self.model_, self.names_
        lam = ca.DM([self.params_[n] for n in names])
        idx = [model.index(n) for n in names]
        sym = ca.MX.sym("lam", len(names))
        sims = self._simulated_all(model, setups, sym, idx)
        f = ca.Function("evaluate", [sym], [ca.densify(e) for pair in sims for e in pair])
        vals = f.call([lam])
        return [(np.asarray(vals[2 * k]).ravel(), np.asarray(vals[2 * k + 1])) for k in range(len(setups))]

    def residuals(self) -> np.ndarray:
        th = np.array([self.params_[n] for n in self.names_]) / self._prob["scale"]
        return np.asarray(self._prob["residuals"](th)).ravel()
