"""The extra starts of ``--multistart N``: a screened multistart.

Why not random starts: with all eight parameters free on varied runs, Eq. 22 has several
valleys nearly as deep as each other (the fin spring K_s below or above the fin's
resonance, added mass traded against drag), and a local fit ends in the valley of its
start. Random starts over the bounds mostly land far out, where a local fit either
stalls (200 iterations, a minute or more) or falls into a shallow valley. With four of
them, 12 of 200 coverage sets missed five or more of the eight parameters at once, and in
each of the 12 a fit started at the truth ended lower than the best of the five starts
(README, Uncertainty).

Screening instead: SCREEN_PER_START * N (at least SCREEN_MIN, rounded up to a power of
two) scrambled Sobol points cover the box of the free parameters, log-uniform where the
lower bound is positive and uniform otherwise. Each costs one simulation of every run
and no Jacobian: on the 220 s of the coverage study's c_f3 design the 64 points of four
starts take 5-7 s, about one local fit from a good start (2-10 s). The screen runs in
the fitting process (the local fits go to the executor). The N points with the lowest
objective, skipping any closer than MIN_SEPARATION (in the unit cube) to one already
taken and then filling up with the next lowest, start the N extra local fits; a point
whose simulation is not finite never does, so there may be fewer. The fit keeps the
lowest optimum. This is the filter step of scatter search / MATLAB's GlobalSearch,
without its merit-function bookkeeping.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from werofi_cg.identify import trust_region
from werofi_cg.identify.options import check_screen_box
from werofi_cg.identify.problem import Problem

METHOD = "sobol-screen"  # recorded by bench.coverage: a study resumed with other starts is refused
SCREEN_MIN = 64
SCREEN_PER_START = 16
# In the screen's unit cube. Of 64 Sobol points the nearest neighbours sit 0.09 apart (median) in 2-D and 0.5 or
# more in 8-D, so this only binds with few free parameters, where the lowest points are often one valley's.
MIN_SEPARATION = 0.15


def screen_size(n: int) -> int:
    """How many points the screen of ``n`` extra starts evaluates: a power of two (Sobol's balance)."""
    want = max(SCREEN_MIN, SCREEN_PER_START * n)
    return 1 << (want - 1).bit_length()


def to_box(u: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Points of the unit cube mapped onto the bounds: log-uniform where the lower bound is positive."""
    logged = lower > 0
    lo = np.where(logged, np.log(np.where(logged, lower, 1.0)), lower)
    hi = np.where(logged, np.log(np.where(logged, upper, 1.0)), upper)
    x = lo + u * (hi - lo)
    return np.where(logged, np.exp(x), x)


def objective(prob: Problem, theta: np.ndarray) -> float:
    """Eq. 22's objective (or the least-squares one) at ``theta``; inf where the simulation is not finite."""
    r = np.asarray(prob.objective_residuals(theta), dtype=float).ravel()
    return trust_region.finite_objective(prob.kind, prob.c, r)


def screened(prob: Problem, n: int, seed: int) -> tuple[list[np.ndarray], int]:
    """Up to ``n`` extra starts (theta) from the screen (module docstring), and how many points it evaluated."""
    if n <= 0:
        return [], 0
    check_screen_box(zip(prob.names, prob.lower, prob.upper))
    m = screen_size(n)
    u = qmc.Sobol(len(prob.names), scramble=True, seed=seed).random_base2(m.bit_length() - 1)
    points = to_box(u, prob.lower, prob.upper)
    values = np.array([objective(prob, p) for p in points])
    order = [int(k) for k in np.argsort(values, kind="stable") if np.isfinite(values[k])]
    taken: list[int] = []
    for k in order:
        if len(taken) < n and all(np.linalg.norm(u[k] - u[j]) >= MIN_SEPARATION for j in taken):
            taken.append(k)
    taken += [k for k in order if k not in taken][: n - len(taken)]  # too few far apart: the next lowest
    return [points[k] for k in taken], m


__all__ = ["METHOD", "MIN_SEPARATION", "objective", "screen_size", "screened", "to_box"]
