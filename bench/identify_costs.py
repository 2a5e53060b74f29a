"""What one residual and one Jacobian of the nine-run identification cost, by both routes, and why.

Routes (identify/problem.py): "compiled" (the default: residuals from ``werofi_simulate``,
Jacobians from the compiled forward sensitivities ``werofi_simulate_sens``) and "casadi"
(the MX graph of ``rk4`` mapaccum differentiated by CasADi through ``fwd8_rk4``, the
route before the compiled sensitivities). Each cost is a median of repeats with the
evaluator's kept result dropped first, so an evaluation is timed, not a cache hit.

The profile: one experiment's C calls alone, on one thread (``simulate_steps`` against
``simulate_sens`` with eight directions): their ratio bounds what a Jacobian can cost
next to a residual, whatever the Python around them does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from bench import timing
from bench.table import Row, row, yes
from bench.timing import fmt_time
from werofi_cg.identify import trust_region
from werofi_cg.identify.problem import Problem
from werofi_cg.identify.runs import Setup

#: Targets from the issue, printed for context (never asserted).
JACOBIAN_OVER_RESIDUAL = 3.0


def _median(fn: Callable[[], object], repeats: int = 3) -> tuple[float, list[float]]:
    sample = timing.measure(fn, repeats=repeats)
    return sample.median, sample.seconds


@contextmanager
def model_steps() -> Iterator[dict[str, float]]:
    """Counts and times the trust region's model minimisations (l1: the LP, lsq: BVLS) while a fit runs."""
    out = {"calls": 0, "seconds": 0.0}
    saved = {name: getattr(trust_region, name) for name in ("l1_step", "lsq_step")}

    def timed(fn: Callable) -> Callable:
        def run(*args: object) -> object:
            start = time.perf_counter()
            try:
                return fn(*args)
            finally:
                out["calls"] += 1
                out["seconds"] += time.perf_counter() - start

        return run

    for name, fn in saved.items():
        setattr(trust_region, name, timed(fn))
    try:
        yield out
    finally:
        for name, fn in saved.items():
            setattr(trust_region, name, fn)


def profile_one(prob: Problem, s: Setup, theta: np.ndarray) -> dict[str, float]:
    """One experiment, one thread: the bare C calls of a residual and of one Jacobian pass."""
    ev = prob.evaluator
    model, p, dp = ev.model, ev.params(s, theta), ev.blocks[0][1]
    nominal, _ = _median(lambda: model.simulate_steps(s.x0, p, s.step, s.n_steps), 5)
    sens, _ = _median(lambda: model.simulate_sens(s.x0, p, dp, s.step, s.n_steps), 5)
    part, _ = _median(lambda: ev._jacobian_part(s, theta, *ev.blocks[0]), 3)
    return {
        "simulate_steps_s": nominal,
        "simulate_sens_s": sens,
        "jacobian_part_s": part,
        "steps": s.n_steps,
        "ns_per_step": 1e9 * nominal / s.n_steps,
        "sens_ns_per_step": 1e9 * sens / s.n_steps,
        "sens_over_nominal": sens / nominal,
    }


def measure(prob: Problem, prob_casadi: Problem, theta0: np.ndarray) -> dict[str, object]:
    """Residual and Jacobian costs by both routes at ``theta0``, and the one-experiment profile."""
    ev = prob.evaluator

    def fresh(fn: Callable) -> Callable[[], object]:
        def run() -> object:
            ev.forget()
            return fn(theta0)

        return run

    res_c, res_c_s = _median(fresh(prob.objective_residuals))
    jac_c, jac_c_s = _median(fresh(prob.objective_jacobian))
    res_ca, res_ca_s = _median(lambda: prob_casadi.residuals(theta0))
    jac_ca, jac_ca_s = _median(lambda: prob_casadi.speed_jacobian(theta0), repeats=1)
    return {
        "compiled_residuals_s": res_c,
        "compiled_jacobian_s": jac_c,
        "casadi_residuals_s": res_ca,
        "casadi_jacobian_s": jac_ca,
        "jacobian_over_compiled_residual": jac_c / res_c,
        "jacobian_over_casadi_residual": jac_c / res_ca,
        "casadi_jacobian_over_casadi_residual": jac_ca / res_ca,
        "directions_per_pass": ev.model.sens_directions,
        "passes_per_experiment": len(ev.blocks),
        "profile_one_experiment": profile_one(prob, ev.setups[0], theta0),
        "samples_s": {
            "compiled_residuals": res_c_s,
            "compiled_jacobian": jac_c_s,
            "casadi_residuals": res_ca_s,
            "casadi_jacobian": jac_ca_s,
        },
    }


def rows(ev: dict[str, object], fd_jacobian_s: float, n_params: int) -> list[Row]:
    res_c, jac_c = ev["compiled_residuals_s"], ev["compiled_jacobian_s"]
    res_ca, jac_ca = ev["casadi_residuals_s"], ev["casadi_jacobian_s"]
    target = f"<= {JACOBIAN_OVER_RESIDUAL:g}x residual"
    return [
        row(
            "  residual r(theta): compiled (werofi_simulate)",
            res_c,
            None,
            f"CasADi MX {fmt_time(res_ca)}",
            res_ca / res_c,
        ),
        row(
            "  dr/dtheta: compiled sensitivities",
            jac_c,
            None,
            f"CasADi AD through rk4 {fmt_time(jac_ca)}",
            jac_ca / jac_c,
        ),
        row(
            "  dr/dtheta next to one residual (compiled)",
            jac_c,
            None,
            f"compiled residual {fmt_time(res_c)}",
            res_c / jac_c,
            f"{target}: {jac_c / res_c:.2f}x {yes(jac_c <= JACOBIAN_OVER_RESIDUAL * res_c)}",
        ),
        row(
            "  dr/dtheta next to one residual (CasADi, as today)",
            jac_c,
            None,
            f"CasADi residual {fmt_time(res_ca)}",
            res_ca / jac_c,
            f"{target}: {jac_c / res_ca:.2f}x {yes(jac_c <= JACOBIAN_OVER_RESIDUAL * res_ca)}",
        ),
        row(
            "  dr/dtheta against 2-point finite differences",
            jac_c,
            None,
            f"{n_params + 1} NumPy residuals {fmt_time(fd_jacobian_s)}",
            fd_jacobian_s / jac_c,
        ),
    ]


def notes(ev: dict[str, object]) -> list[str]:
    prof = ev["profile_one_experiment"]
    return [
        f"Jacobian costs: compiled {fmt_time(ev['compiled_jacobian_s'])} = "
        f"{ev['jacobian_over_compiled_residual']:.2f} compiled residuals ({fmt_time(ev['compiled_residuals_s'])}) = "
        f"{ev['jacobian_over_casadi_residual']:.2f} CasADi residuals ({fmt_time(ev['casadi_residuals_s'])}); "
        f"CasADi AD {fmt_time(ev['casadi_jacobian_s'])} = {ev['casadi_jacobian_over_casadi_residual']:.1f} CasADi "
        f"residuals. {ev['passes_per_experiment']} pass(es) of {ev['directions_per_pass']} directions per experiment.",
        f"  Profile, one experiment on one thread ({prof['steps']} steps): werofi_simulate "
        f"{fmt_time(prof['simulate_steps_s'])} ({prof['ns_per_step']:.0f} ns/step), werofi_simulate_sens "
        f"{fmt_time(prof['simulate_sens_s'])} ({prof['sens_ns_per_step']:.0f} ns/step, "
        f"{prof['sens_over_nominal']:.2f}x), the whole Jacobian part with sampling, marker and estimator "
        f"{fmt_time(prof['jacobian_part_s'])}: the sensitivity integration itself bounds the ratio.",
    ]
