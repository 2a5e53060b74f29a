"""Runs that would determine baseline coefficients the data leave open (``design --candidates c_f3``).

Why: some of the eight are not determined by a data set at all (c_f3, the fin's axial drag, on
short straight runs: its profile interval is its whole bound range, identify/profile.py), and
the question is then not which effect is missing but which runs would pin the coefficient down.
A D_s-optimal design: every free baseline parameter stays a nuisance, and each run added is the
gait that most reduces sum_k log h_k, with h_k coefficient k's predicted 95% half-width from the
least-absolute-deviation sandwich over the measured and the chosen runs
(criterion.coefficient_half_widths), linearised at the baseline fit. Noise and n_eff are as for
an effect (criterion.py): the measured runs' residual, a planned run's Gaussian speed noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from werofi_cg.design.columns import baseline_columns
from werofi_cg.design.criterion import Block, Candidate, Prediction, add_greedily, coefficient_half_widths
from werofi_cg.design.gaits import Probe, row_norm
from werofi_cg.diagnose.ranking import effective_samples
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.runs import speed_noise
from werofi_cg.identify.uncertainty import blocks as residual_blocks


def as_candidates(base: Identification, names: list[str]) -> list[Candidate]:
    """Baseline coefficients as design candidates: their name as the effect, their fitted value as typical."""
    return [Candidate(n, (n,), (float(base.params_[n]),)) for n in names]


@dataclass(frozen=True, eq=False)
class CoefficientsView:
    """The linear view of every free baseline parameter: measured block, a block per feasible gait."""

    names: list[str]
    indices: list[int]  # in base.names_, the columns of J0
    measured: Block
    planned: list[Block]
    n_eff: float

    def predict(self, chosen: list[int], extra: int | None = None) -> dict[str, Prediction]:
        """Each coefficient's half-width with runs ``chosen`` (and ``extra``) added; no detection."""
        picks = chosen + ([extra] if extra is not None else [])
        blocks = [self.measured] + [self.planned[k] for k in picks]
        n0 = self.measured.w.size
        n_new = sum(b.w.size for b in blocks[1:])
        n_eff = self.n_eff + self.n_eff / n0 * n_new
        h = coefficient_half_widths(blocks, self.indices, (n0 + n_new) / max(n_eff, 1.0))
        return {n: Prediction(math.nan, math.nan, {n: float(v)}) for n, v in zip(self.names, h)}


def view(base: Identification, ok: list[Probe], names: list[str], kappa: float, sigma_pos: float) -> CoefficientsView:
    """The coefficients' view at the baseline fit (noise as plan._measured_block and _planned_blocks)."""
    j0, r = baseline_columns(base, base.setups_, dict(base.params_))
    sigma = kappa * np.concatenate([speed_noise(s) for s in base.setups_])
    w = np.concatenate([s.weights for s in base.setups_])
    groups, rates = residual_blocks(base.setups_)
    measured = Block(j0, {}, w, sigma, r)
    setups = [p.setup for p in ok]
    j_all, _ = baseline_columns(base, setups, dict(base.params_))
    planned, start = [], 0
    for s in setups:
        part = slice(start, start + s.v_meas.size)
        start = part.stop
        planned.append(Block(j_all[part], {}, s.weights, sigma_pos * row_norm(s)))
    indices = [base.names_.index(n) for n in names]
    return CoefficientsView(names, indices, measured, planned, effective_samples(r, groups, rates))


def _log_widths(preds: dict[str, Prediction]) -> float:
    """Minus the sum of log half-widths: what the greedy maximises (a NaN width never wins)."""
    key = -sum(math.log(max(p.half_width[n], 1e-300)) for n, p in preds.items())
    return key if math.isfinite(key) else -math.inf


def greedy(v: CoefficientsView, n_gaits: int, budget: int) -> list[tuple[int, dict[str, Prediction]]]:
    """Add ``budget`` runs one at a time, each the gait with the smallest sum of log half-widths."""
    return add_greedily(v.predict, n_gaits, budget, _log_widths)
