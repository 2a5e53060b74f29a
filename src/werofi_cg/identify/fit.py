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

import dataclasses
import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.identify import intervals, ipopt, starts, trust_region
from werofi_cg.identify.bootstrap import apply_bootstrap
from werofi_cg.identify.bounds import Bounds, free_bounds
from werofi_cg.identify.ipopt import IpoptSettings
from werofi_cg.identify.options import HESSIANS, OBJECTIVES, SOLVERS, Hessian, Objective, Solver, check_choice
from werofi_cg.identify.problem import SPEED_EPS, Problem, build_problem, simulated_all
from werofi_cg.identify.profile import INTERVAL_MODES, IntervalMode
from werofi_cg.identify.repeated import solve_starts
from werofi_cg.identify.runs import Setup, setup, step_errors, tolerance_step
from werofi_cg.measurements.dataset import Dataset
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.steps import DEFAULT_TOL

__all__ = ["BASELINE", "OBJECTIVES", "SOLVERS", "SPEED_EPS", "Bounds", "FitError", "Identification", "free_bounds"]

BASELINE = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s")


class FitError(RuntimeError):
    """The solver did not converge: the message says why."""


@dataclass(frozen=True)
class _Solved:
    """One start's outcome, whichever solver ran."""

    theta: np.ndarray
    success: bool
    status: str
    iterations: int
    objective: float
    speed_jacobian: np.ndarray | None = None  # dr/dtheta at ``theta`` when the solver already has it


@dataclass
class Identification:
    """Fit the free parameters to a data set (Eq. 22); results end in ``_``.

    Parameters
    ----------
    free : names identified; default the eight of MODEL.md Sec. 4 plus ``extra_free``.
    extra_free : effect parameters freed in addition (``--free``).
    fix : parameters held at a value (``--fix NAME=VALUE``), removed from ``free``.
    objective : "l1" (Eq. 22), "lsq" (speed) or "lsq-position".
    step, step_tol : a fixed RK4 step [s] for every experiment; without one (default), each
        experiment's step keeps its marker within ``step_tol`` m (runs.tolerance_step), measured
        at the start and pinned in ``experiment_steps`` (by name), which variants inherit.
    multistart : extra starts, the lowest of a seeded Sobol screen of the bounds (starts.py).
    seed : seeds the multistart's screen and the bootstrap's noise.
    solver, hessian : "trust-region" or "ipopt"; Ipopt's Hessian (ipopt.py).
    intervals : "linear" (uncertainty.gaussian_covariance), "auto" (the calibrated sandwich,
        uncertainty.sandwich, and profile intervals, profile.py, for the parameters whose linear
        interval fails its checks) or "profile" (profiles for all). Profiles cost constrained
        refits, and a profile below the optimum restarts the fit there (intervals.settle), so these
        modes can move the estimate; "linear" stays the default (coverage: README, Uncertainty).
    bootstrap : parametric bootstrap refits (bootstrap.py) for every interval when > 0.

    Fitted attributes: ``names_``, ``params_``, ``objective_value_``, ``problem_`` (the
    :class:`Problem`), ``jacobian_`` (d r / d lambda at the optimum), ``uncertainty_``,
    ``experiments_``, ``error_percent_``, ``noise_floor_percent_``, ``setups_``,
    ``profile_cost_`` (profile.ProfileCost, or None for linear intervals), ``restarts_`` (restarts
    from a profile point below the fit's objective, intervals.settle), ``screened_`` (points the
    multistart's screen evaluated), ``best_start_`` (the start whose optimum was kept: 0 the given
    one, k the k-th extra).
    ``uncertainty_.kind[name]`` says which kind each interval is.
    """

    extra_free: list[str] = field(default_factory=list)
    fix: dict[str, float] = field(default_factory=dict)
    objective: Objective = "l1"
    step: float | None = None
    step_tol: float = DEFAULT_TOL
    experiment_steps: dict[str, float] = field(default_factory=dict)
    multistart: int = 0
    seed: int = 0
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    start: dict[str, float] = field(default_factory=dict)
    base: dict[str, float] = field(default_factory=dict)  # other parameter values by name
    max_iter: int = 200
    solver: Solver = "trust-region"
    hessian: Hessian = "auto"  # Ipopt only
    tol: float = 1e-9
    verbose: bool = True
    ipopt_print: int = 0  # Ipopt's print level (5: its own iteration table)
    ipopt_options: dict[str, object] = field(default_factory=dict)  # raw Ipopt options by name
    intervals: IntervalMode = "linear"  # "auto": profiles where linear ones fail; "profile": all
    check_linear: bool = True  # "linear": say which intervals "auto" would profile (intervals.distrusted)
    # Compare the measured speed with the simulated one as the camera's noise biases it (runs.Setup):
    # without, the estimate itself is biased (c_m about 11% low) and no interval covers its truth.
    noise_bias: bool = True
    bootstrap: int = 0  # parametric bootstrap refits for the intervals (bootstrap.py; seeded by ``seed``)

    def __post_init__(self) -> None:
        check_choice("--objective", self.objective, OBJECTIVES)
        check_choice("--intervals", self.intervals, INTERVAL_MODES)
        check_choice("--solver", self.solver, SOLVERS)
        check_choice("--hessian", self.hessian, HESSIANS)
        if self.step is not None and not (self.step > 0 and math.isfinite(self.step)):
            raise UsageError(f"--step must be a positive number, got {self.step!r}")
        if not (self.step_tol > 0 and math.isfinite(self.step_tol)):
            raise UsageError(f"--tol must be a positive number of metres, got {self.step_tol!r}")

    @property
    def free(self) -> list[str]:
        names = [n for n in BASELINE if n not in self.fix]
        names += [n for n in self.extra_free if n not in names and n not in self.fix]
        return names

    def variant(self, free: Sequence[str] = (), **changes: object) -> Identification:
        """The same fit options with ``free`` parameters freed too and ``changes`` applied (unfitted).

        The one way refits, probes and comparisons derive a fit from another, so none of them
        drops an option (the noise-biased comparison, the solver) that the original had.
        """
        extra = [*self.extra_free, *(n for n in free if n not in self.extra_free)]
        return dataclasses.replace(self, extra_free=extra, **changes)

    # ------------------------------------------------------------------ problem
    def build(self, model: CompiledModel, setups: list[Setup]) -> Problem:
        """The problem of fitting the free parameters on ``setups`` (problem.py)."""
        names = self.free
        info = free_bounds(model, names, self.fix, self.bounds, self.start)
        return build_problem(
            model,
            setups,
            names,
            np.array([info[n].scale for n in names]),
            np.array([info[n].lower for n in names]),
            np.array([info[n].upper for n in names]),
            np.array([info[n].start for n in names]),
            self.objective,
        )

    def _trust_region(self, prob: Problem, theta0: np.ndarray, label: str) -> _Solved:
        last: list[tuple[np.ndarray, np.ndarray]] = []

        def residuals(theta: np.ndarray) -> np.ndarray:
            return np.asarray(prob.objective_residuals(theta)).ravel()

        def jacobian(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            jac, r = prob.objective_jacobian(theta)
            jac = np.asarray(jac)
            last[:] = [(theta.copy(), jac)]
            return jac, np.asarray(r).ravel()

        res = trust_region.minimize(
            prob.kind,
            residuals,
            jacobian,
            theta0,
            prob.lower,
            prob.upper,
            prob.c,
            tol=self.tol,
            max_iter=self.max_iter,
            label=label,
            verbose=self.verbose,
        )
        # The speed residuals' Jacobian, when the solver's last one is it and was taken at the optimum.
        jac = None
        if last and self.objective != "lsq-position" and np.array_equal(last[0][0], res.theta):
            jac = last[0][1]
        return _Solved(res.theta, res.success, res.status, res.iterations, res.objective, jac)

    def _solve_one(self, prob: Problem, theta0: np.ndarray, label: str) -> _Solved:
        """One start, by the chosen solver."""
        if self.solver == "trust-region":
            return self._trust_region(prob, theta0, label)
        settings = IpoptSettings(
            self.tol, self.max_iter, self.ipopt_print, tuple(self.ipopt_options.items()), self.verbose
        )
        theta, stats, fval = ipopt.solve_auto(prob, theta0, label, self.hessian, settings)
        return _Solved(theta, bool(stats["success"]), str(stats["return_status"]), int(stats["iter_count"]), fval)

    def check(self, model: CompiledModel | None = None) -> dict[str, Bounds]:
        """Validate names and values of free, fixed, bounded and started parameters."""
        model = model or compiled()
        for name, value in (self.fix | self.base).items():
            model.params(**{name: value})  # validates name and value
        return free_bounds(model, self.free, self.fix, self.bounds, self.start)

    def _setup(self, model: CompiledModel, experiment: object, base: dict[str, float]) -> Setup:
        step = self.step or self.experiment_steps.get(experiment.name)
        if step is None:
            start = {n: b.start for n, b in free_bounds(model, self.free, self.fix, self.bounds, self.start).items()}
            step = tolerance_step(model, experiment, base | start, self.step_tol)
            self.experiment_steps = self.experiment_steps | {experiment.name: step}
        s = setup(model, experiment, step, base)
        if self.noise_bias and s.velocity is not None:
            from werofi_cg.identify.runs import speed_noise

            s = dataclasses.replace(s, speed_noise_var=speed_noise(s) ** 2)
        return s

    def _prepare(self, dataset: Dataset, model: CompiledModel) -> Problem:
        base = dict(self.base) | dict(self.fix)
        self.setups_ = [self._setup(model, e, base) for e in dataset.identify]
        self.validate_setups_ = [self._setup(model, e, base) for e in dataset.validate]
        self.model_, self.step_errors_, self.step_warnings_ = model, {}, []  # _check_steps fills them after a fit
        self.problem_ = self.build(model, self.setups_)
        return self.problem_

    def fit(self, dataset: Dataset, model: CompiledModel | None = None, executor: object = None) -> Identification:
        """Identify the free parameters on ``dataset``'s identify runs; ``executor`` runs the starts and bootstrap."""
        model = model or compiled()
        self.check(model)
        prob = self._prepare(dataset, model)
        t0 = time.perf_counter()
        extra, self.screened_ = starts.screened(prob, self.multistart, self.seed)
        best, self.best_start_ = None, 0
        for k, solved in enumerate(solve_starts(self, prob, [prob.theta0, *extra], dataset, executor)):
            if best is None or (solved.success and (not best.success or solved.objective < best.objective)):
                best, self.best_start_ = solved, k
        self.solve_seconds_ = time.perf_counter() - t0
        self.status_ = best.status
        self.iterations_ = best.iterations
        if not best.success:
            raise FitError(
                f"{self.solver} did not converge: {self.status_} after {self.iterations_} iterations "
                f"(objective {best.objective:.6g}); try --multistart, other --start values or fewer --free"
            )
        self.names_ = list(prob.names)
        intervals.settle(self, free_bounds(model, self.names_, self.fix, self.bounds, self.start), best)
        self._check_steps(model)
        self._assess()
        if self.bootstrap:
            self.uncertainty_ = apply_bootstrap(self, executor)
        return self

    def evaluate(
        self,
        dataset: Dataset,
        params: dict[str, float],
        model: CompiledModel | None = None,
    ) -> Identification:
        """Set up as after ``fit`` but at given parameter values (e.g. a fit.json), without solving."""
        model = model or compiled()
        info = self.check(model)
        prob = self._prepare(dataset, model)
        self.names_ = list(prob.names)
        self.params_ = {
            n: float(min(max(params.get(n, info[n].start), info[n].lower), info[n].upper)) for n in self.names_
        }
        self.status_, self.iterations_, self.solve_seconds_ = "given", 0, 0.0
        self.screened_, self.best_start_ = 0, 0
        r = self.residuals()
        self.objective_value_ = float(np.sum(prob.weights * np.abs(r)) / prob.weights.sum())
        self.restarts_ = 0
        intervals.assign(self, info, None)
        self._assess()
        return self

    def _check_steps(self, model: CompiledModel) -> None:
        """Each identify experiment's step-doubling error at the optimum (``step_errors_``), warned above tol."""
        tol = None if self.step is not None else self.step_tol
        self.step_errors_, self.step_warnings_ = step_errors(model, self.setups_, self.params_, tol)

    def _assess(self) -> None:
        """Noise floors, per-experiment errors and simulations at the fitted parameters."""
        from werofi_cg.identify.uncertainty import error_percent, noise_floor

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
        return self.jacobian_

    def simulated(self, setups: list[Setup]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Simulated speed (n,) and marker positions (n, 2) at the fitted parameters."""
        ev = getattr(getattr(self, "problem_", None), "evaluator", None)
        if ev is not None:  # the compiled loops, without building a CasADi graph per experiment
            return ev.simulate(setups, self.problem_.theta(self.params_))
        import casadi as ca

        names = self.names_
        sym = ca.MX.sym("lam", len(names))
        sims = simulated_all(self.model_, setups, sym, names)
        f = ca.Function("evaluate", [sym], [ca.densify(e) for pair in sims for e in pair])
        vals = f.call([ca.DM([self.params_[n] for n in names])])
        return [(np.asarray(vals[2 * k]).ravel(), np.asarray(vals[2 * k + 1])) for k in range(len(setups))]

    @functools.cached_property
    def servo_power_(self) -> object:
        """Measured against simulated servo power and the loss model fitted to it (servo_loss.py), at the fit.

        None when no experiment has P columns. Computed on first access, after the hydrodynamic fit.
        """
        from werofi_cg.identify.servo_loss import assess_fit

        return assess_fit(self)

    def residuals(self) -> np.ndarray:
        """Speed residuals r = v_meas - v_sim at the fitted parameters (all identify samples)."""
        return np.asarray(self.problem_.residuals(self.problem_.theta(self.params_))).ravel()
