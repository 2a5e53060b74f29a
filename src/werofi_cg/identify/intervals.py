"""The fit's intervals: linear, calibrated sandwich, profiles; and the restart a profile can force.

Why a module of its own: choosing an interval kind needs the fit's problem, residuals and
runs, and a profile that finds a lower objective than the fit's changes the fit itself
(``settle``). Keeping both here leaves fit.py the solve.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from werofi_cg.identify.bounds import Bounds

# identify.fit's Identification and _Solved: not imported, fit.py imports this module.
Identification = Any
_Solved = Any

RESTARTS = 2  # restarts of the fit from a lower profile point, at most


def assign(fit: Identification, info: dict[str, Bounds], last_jacobian: np.ndarray | None) -> np.ndarray | None:
    """Set ``fit.uncertainty_``, ``jacobian_``, ``profile_cost_``; return a lower profile point's theta, or None.

    "linear" keeps the first covariance (uncertainty.gaussian_covariance): the calibrated
    sandwich is narrower and, while the fitted estimate is biased (python -m bench.coverage), covers
    less; it and the profiles are what "auto" and "profile" use.
    """
    from werofi_cg.identify.profile import Profiler, apply_profiles
    from werofi_cg.identify.runs import speed_noise
    from werofi_cg.identify.uncertainty import assess, blocks, default_covariance, sandwich

    prob = fit.problem_
    th = prob.theta(fit.params_)
    jac = last_jacobian if last_jacobian is not None else np.asarray(prob.speed_jacobian(th)[0])
    fit.jacobian_ = jac / prob.scale
    fit.profile_cost_ = None
    # With --bootstrap the linear intervals are replaced (bootstrap.py): nothing to distrust.
    unchecked = fit.intervals == "linear" and (not fit.check_linear or fit.bootstrap > 0)
    if fit.objective == "lsq-position" or unchecked:
        fit.uncertainty_ = assess(fit.names_, fit.params_, info, default_covariance(fit))
        return None
    res = fit.residuals()
    groups, rates = blocks(fit.setups_)
    noise = np.concatenate([speed_noise(s) for s in fit.setups_])
    c = prob.weights / prob.weights.sum()  # the speed residuals' c (prob.c is the objective's)
    parts = sandwich(jac, res, c, groups, rates, fit.objective == "l1", noise, fit.setups_)
    calibrated = assess(fit.names_, fit.params_, info, parts.covariance * np.outer(prob.scale, prob.scale))
    at_bound = np.array([n in calibrated.at_bound for n in fit.names_])
    profiler = Profiler(prob, th, parts.hessian, parts.score, at_bound)
    if fit.intervals == "linear":
        linear = assess(fit.names_, fit.params_, info, default_covariance(fit))
        fit.uncertainty_ = distrusted(linear, profiler, calibrated)
        return None
    fit.uncertainty_ = apply_profiles(calibrated, profiler, prob.scale, fit.intervals)
    fit.profile_cost_ = profiler.cost
    return profiler.cost.lowest


def distrusted(unc: Any, profiler: Any, calibrated: Any) -> Any:
    """``unc`` with ``why`` and one warning naming each linear interval that ``auto`` would profile.

    Why: the default intervals are linear for cost, and with many parameters free some of them
    miss their truth far more often than 5% (K_s with all eight free: README, Uncertainty). The
    checks cost two objective values per parameter, not a profile, so the fit can say which
    of its linear intervals the data do not support.
    """
    from dataclasses import replace

    why = {}
    for k, name in enumerate(unc.names):
        reason = profiler.distrust(k, calibrated.correlation)
        if reason is not None:
            why[name] = reason
    if not why:
        return unc
    warning = (
        f"the linear intervals of {', '.join(why)} rest on a linearisation these data do not support "
        "(why_not_linear in fit.json says why for each); --intervals auto replaces them by profile-likelihood "
        "intervals (README: Uncertainty)"
    )
    return replace(unc, why=why, warnings=[*unc.warnings, warning])


def settle(fit: Identification, info: dict[str, Bounds], solved: _Solved) -> None:
    """Adopt ``solved`` and assign intervals; where a profile reaches a lower objective, refit from there.

    A profile refit below the fit's objective shows that the fit stopped in a shallower
    valley (with eight free parameters it does, python -m bench.coverage): the intervals
    around it would be centred on the wrong point. The fit restarts from the lowest
    profile point, at most RESTARTS times; ``fit.restarts_`` counts them.
    """
    fit.restarts_ = 0
    first = solved.objective
    spent = None  # the profile cost of the rounds before the last
    while True:
        fit.params_ = {n: float(v) for n, v in zip(fit.problem_.names, solved.theta * fit.problem_.scale)}
        fit.objective_value_ = solved.objective
        lower = assign(fit, info, solved.speed_jacobian)
        if spent is not None:  # profile_cost_ counts every round, not only the last
            cost = fit.profile_cost_
            cost.refits, cost.simulations = cost.refits + spent.refits, cost.simulations + spent.simulations
            cost.seconds, cost.unconverged = cost.seconds + spent.seconds, cost.unconverged + spent.unconverged
        spent = fit.profile_cost_
        if lower is None or fit.restarts_ >= RESTARTS:
            break
        t0 = time.perf_counter()
        again = fit._solve_one(fit.problem_, lower, f"restart {fit.restarts_ + 1} from a profile")
        fit.solve_seconds_ += time.perf_counter() - t0
        if not (again.success and again.objective < solved.objective):
            break
        fit.restarts_ += 1
        fit.status_, fit.iterations_ = again.status, fit.iterations_ + again.iterations
        solved = again
    if fit.restarts_:
        fit.uncertainty_.warnings.append(
            f"the fit restarted {fit.restarts_} time(s) from a profile point below its first optimum "
            f"(objective {first:.6g} -> {solved.objective:.6g}): its start led into a shallower valley"
        )
