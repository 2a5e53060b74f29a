"""The design criterion: how well a set of runs would tell a candidate effect from a re-tuning.

A T-optimal criterion (Atkinson and Fedorov): the alternative, the baseline with the candidate
at its typical value phi_t, is fitted to the measured runs (its baseline lambda_1, plan.py);
the data it predicts are then compared with the best the baseline alone can do on all runs,
measured and planned, since the baseline is re-tuned on all of them. Linearised at lambda_1,
with J0 the residual's Jacobian for the baseline parameters, J_E phi_t the candidate's
signature at its typical value (a secant, columns.py) and W the time weights, stacked over
every run:

    s = J_E phi_t - J0 delta*,  delta* = argmin sum w (J_E phi_t - J0 delta)^2, lower <= lambda_1 + delta <= upper,

the part of the signature that no re-tuning can mimic. Unlike ranking.py every baseline
parameter is re-tuned, those on a bound only away from it: on the enlarged set they may leave
the bound, and leaving them out overstates what new runs show.

Its detection is the refit's own test (as ranking._detection): the Laplace likelihood ratio
LR = 2 n_eff ln(S_with / S_noise), S = sum w |e|, is the noncentrality of chi2(k, LR), and the
refit confirms the effect (Delta AIC < -10) with probability P(chi2(k, LR) > 10 + 2k). On a
measured run the noise is the alternative's residual r_1 there (S_with has r_1 - s); on a
planned run it is Gaussian speed noise of std sigma_i = kappa sigma_pos |D_i| (the data set's
position noise through the speed estimator's row D_i, kappa >= 1 the measured error over the
noise floor), and E|eps - s| = sigma sqrt(2/pi) exp(-s^2 / 2 sigma^2) + s erf(s / sqrt(2) sigma)
stands for |e - s|. n_eff grows by the measured runs' ratio n_eff / n per planned sample. With no run added this
is not ranking's ``detection_probability`` (linearised at the baseline fit, derivative at 0,
bound parameters left out); design.json records both.

The interval half-width is the D_s part: the candidate's block of the least-absolute-deviation
sandwich A^-1 B A^-1 over [J0, J_E], A = sum w 2 f(0) J J^T with f(0) = 1 / (sqrt(2 pi) sigma),
B = (n / n_eff) sum w^2 J J^T, times 1.96.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq, lsq_linear
from scipy.special import erf
from scipy.stats import ncx2

from werofi_cg.diagnose.ranking import DETECT, SIGNIFICANT_DAIC

Z95 = 1.959963984540054
__all__ = [
    "DETECT",
    "Block",
    "Box",
    "Candidate",
    "Prediction",
    "add_greedily",
    "coefficient_half_widths",
    "detection",
    "predict",
    "score",
    "target_noncentrality",
]


@dataclass(frozen=True)
class Candidate:
    """A candidate effect: its parameters and their typical ("on") values."""

    effect: str
    parameters: tuple[str, ...]
    typical: tuple[float, ...]

    @property
    def k(self) -> int:
        return len(self.parameters)


@dataclass(frozen=True, eq=False)
class Block:
    """The linear view of some runs at the fit: baseline and candidate columns, weights, noise."""

    j0: np.ndarray  # (n, p0) d r / d lambda, baseline parameters the fit can move
    je: dict[str, np.ndarray]  # effect -> (n, k) d r / d phi at phi = 0
    w: np.ndarray  # (n,) trapezoid weights [s]
    sigma: np.ndarray  # (n,) Gaussian-equivalent speed noise std [m/s]
    r: np.ndarray | None = None  # measured residual at the fit; None for a planned run


@dataclass(frozen=True, eq=False)
class Box:
    """How far the re-tuning may move each baseline parameter: its bounds less its fitted value."""

    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class Prediction:
    """What the refit of one candidate would show on a set of runs."""

    noncentrality: float  # LR of the refit's test at the typical value
    detection_probability: float
    half_width: dict[str, float]  # 95% interval half-width per parameter


def threshold(k: int) -> float:
    """The refit's LR threshold: Delta AIC = 2k - LR < SIGNIFICANT_DAIC."""
    return -SIGNIFICANT_DAIC + 2 * k


def detection(lr: float, k: int) -> float:
    """P(chi2(k, lr) > threshold): the chance that the refit confirms the effect."""
    return float(ncx2.sf(threshold(k), k, lr)) if lr > 0 else 0.0


def target_noncentrality(k: int, probability: float = 0.9) -> float:
    """The noncentrality at which the refit confirms the effect with ``probability``."""
    return float(brentq(lambda lam: detection(lam, k) - probability, 1e-6, 1e4))


def expected_abs(s: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """E|eps - s| for eps ~ N(0, sigma^2)."""
    sigma = np.maximum(sigma, 1e-300)
    return sigma * math.sqrt(2 / math.pi) * np.exp(-(s**2) / (2 * sigma**2)) + s * erf(s / (math.sqrt(2) * sigma))


def retune(gram: np.ndarray, rhs: np.ndarray, box: Box | None) -> np.ndarray:
    """The re-tuning delta minimising ||W^1/2 (J_E phi_t - J0 delta)||^2 given J0^T W J0 and J0^T W J_E phi_t,
    inside ``box`` (the bounds less the fitted values; None: unbounded)."""
    if box is None:
        return np.linalg.pinv(gram) @ rhs
    d = np.sqrt(np.maximum(np.diag(gram), 1e-300))  # columns to unit scale, then a Cholesky factor
    g = gram / np.outer(d, d) + 1e-12 * np.eye(len(d))
    chol = np.linalg.cholesky(g).T  # g = chol^T chol
    target = np.linalg.solve(chol.T, rhs / d)
    res = lsq_linear(chol, target, bounds=(box.lower * d, box.upper * d), method="bvls")
    return res.x / d


def _signatures(blocks: list[Block], c: Candidate, box: Box | None) -> list[np.ndarray]:
    """P J_E phi_t on every block, the (bounded) re-tuning over all of them (module docstring)."""
    t = np.asarray(c.typical)
    a0 = sum(b.j0.T @ (b.w[:, None] * b.j0) for b in blocks)
    rhs = sum(b.j0.T @ (b.w * (b.je[c.effect] @ t)) for b in blocks)
    beta = retune(a0, rhs, box)
    return [b.je[c.effect] @ t - b.j0 @ beta for b in blocks]


def noncentrality(blocks: list[Block], c: Candidate, n_eff: float, box: Box | None = None) -> float:
    """The refit's likelihood ratio on ``blocks`` with the effect at its typical value."""
    sigs = _signatures(blocks, c, box)
    s_noise = s_with = 0.0
    for b, s in zip(blocks, sigs):
        if b.r is not None:
            s_noise += float(np.sum(b.w * np.abs(b.r)))
            s_with += float(np.sum(b.w * np.abs(b.r - s)))
        else:
            s_noise += float(np.sum(b.w * b.sigma)) * math.sqrt(2 / math.pi)
            s_with += float(np.sum(b.w * expected_abs(s, b.sigma)))
    return max(2 * n_eff * math.log(max(s_with, 1e-300) / max(s_noise, 1e-300)), 0.0)


def _sandwich_sd(blocks: list[Block], effect: str | None, inflation: float) -> np.ndarray:
    """Standard deviations over [J0, J_E] (J0 alone for ``effect`` None) from the LAD sandwich."""
    a = b_mat = 0.0
    for b in blocks:
        jj = b.j0 if effect is None else np.hstack([b.j0, b.je[effect]])
        f0 = 1 / (math.sqrt(2 * math.pi) * np.maximum(b.sigma, 1e-300))
        a = a + jj.T @ ((b.w * 2 * f0)[:, None] * jj)
        b_mat = b_mat + jj.T @ ((b.w**2)[:, None] * jj)
    a_inv = np.linalg.pinv(a)
    return np.sqrt(np.maximum(np.diag(inflation * a_inv @ b_mat @ a_inv), 0.0))


def half_widths(blocks: list[Block], c: Candidate, inflation: float) -> dict[str, float]:
    """95% half-widths of the candidate's parameters from the LAD sandwich (module docstring)."""
    sd = _sandwich_sd(blocks, c.effect, inflation)[blocks[0].j0.shape[1] :]
    return {n: float(Z95 * v) for n, v in zip(c.parameters, sd)}


def coefficient_half_widths(blocks: list[Block], indices: list[int], inflation: float) -> np.ndarray:
    """95% half-widths of baseline parameters ``indices`` (columns of J0), every baseline parameter free.

    The D_s part for a coefficient the data leave open (design/coefficients.py): the same sandwich
    as ``half_widths`` with no candidate column.
    """
    return Z95 * _sandwich_sd(blocks, None, inflation)[indices]


def predict(blocks: list[Block], c: Candidate, n_eff: float, n_samples: int, box: Box | None = None) -> Prediction:
    """Noncentrality, detection probability and half-widths of candidate ``c`` on ``blocks``."""
    lr = noncentrality(blocks, c, n_eff, box)
    return Prediction(lr, detection(lr, c.k), half_widths(blocks, c, n_samples / max(n_eff, 1.0)))


def add_greedily(
    predict: Callable[[list[int], int], dict[str, Prediction]],
    n_gaits: int,
    budget: int,
    key: Callable[[dict[str, Prediction]], Any],
) -> list[tuple[int, dict[str, Prediction]]]:
    """Add ``budget`` gaits one at a time, each the one whose predictions (with those chosen) have the
    largest ``key``; ties keep the first gait. The one greedy loop of both designs (plan.py, coefficients.py)."""
    chosen: list[int] = []
    out = []
    for _ in range(budget):
        best, best_key, best_pred = 0, None, {}
        for g in range(n_gaits):
            preds = predict(chosen, g)
            k = key(preds)
            if best_key is None or k > best_key:
                best, best_key, best_pred = g, k, preds
        chosen.append(best)
        out.append((best, best_pred))
    return out


def score(predictions: list[Prediction], targets: list[float]) -> tuple[float, float]:
    """What the greedy selection maximises: the noncentralities capped at their 90% target, summed;
    then (ties) the uncapped ratios summed."""
    ratios = [p.noncentrality / t for p, t in zip(predictions, targets)]
    return sum(min(r, 1.0) for r in ratios), sum(ratios)
