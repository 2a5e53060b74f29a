"""The next experiments: a greedy T-optimal design over the gaits the fish can swim.

``design`` fits (or evaluates) the baseline, scores the library's effects at the fit
(diagnose/ranking.py), probes every gait of the grid (gaits.py) and then adds runs one at a
time: each time the gait that most raises the candidates' noncentralities at their typical
values, capped at the value where the refit would confirm them with probability 0.9
(criterion.py), with the baseline re-tuned on the measured and the chosen runs together.
Nothing here writes files (record.py turns a Design into design.json).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from werofi_cg.design.coefficients import as_candidates
from werofi_cg.design.coefficients import greedy as coefficient_greedy
from werofi_cg.design.coefficients import view as coefficient_view
from werofi_cg.design.columns import columns
from werofi_cg.design.criterion import (
    Block,
    Box,
    Candidate,
    Prediction,
    add_greedily,
    predict,
    score,
    target_noncentrality,
)
from werofi_cg.design.gaits import (
    HEADINGS,
    Gait,
    Probe,
    ServoLimits,
    grid,
    position_noise_of,
    probe,
    row_norm,
    spread_heading,
)
from werofi_cg.diagnose.ranking import ScoreTest, effective_samples, linearize, score_tests
from werofi_cg.errors import UsageError
from werofi_cg.identify.fit import FitError, Identification
from werofi_cg.identify.runs import speed_noise
from werofi_cg.identify.uncertainty import blocks
from werofi_cg.measurements.dataset import Dataset
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.steps import DEFAULT_TOL

CURRENT = "water_current"  # the one library effect that makes the heading matter


@dataclass(frozen=True)
class Suggestion:
    """One suggested run and what the candidates would reach once it (and those before it) is added."""

    gait: Gait
    duration_s: float
    peak_torque_nm: float
    peak_power_w: float
    predictions: dict[str, Prediction]


@dataclass(frozen=True)
class Design:
    """The suggested runs in order, and the predictions on the data as it is."""

    candidates: list[Candidate]
    now: dict[str, Prediction]  # on the measured runs alone
    diagnosis_detection: dict[str, float]  # ranking's detection_probability, for comparison
    runs: list[Suggestion]
    gaits_probed: int
    gaits_refused: int  # beyond the servo limits
    limits: ServoLimits
    noise: dict[str, float]  # position noise, kappa, rate
    baseline: dict[str, float]
    alternatives: dict[str, dict[str, float]]  # per candidate: the baseline fitted with it at its typical value
    warnings: list[str] = field(default_factory=list)
    kind: str = "effects"  # or "coefficients": baseline parameters to determine (coefficients.py)


def resolve_candidates(model: CompiledModel, names: list[str] | None, tests: list[ScoreTest]) -> list[Candidate]:
    """Effects by effect or parameter name; default those this data cannot tell from a re-tuning."""
    by_param = {p: e for e, ps in model.effects.items() for p in ps}
    if names is None:
        chosen = [t.effect for t in tests if not t.distinguishable] or [t.effect for t in tests]
    else:
        chosen = []
        for n in names:
            effect = n if n in model.effects else by_param.get(n)
            if effect is None:
                known = ", ".join(sorted(model.effects) + sorted(by_param))
                raise UsageError(f"--candidates {n}: no effect has that name or parameter; known: {known}")
            if effect not in chosen:
                chosen.append(effect)
    out = []
    for e in chosen:
        params = tuple(model.effects[e])
        typical = tuple(float(model.param_info[p].typical or 0.0) for p in params)
        if not any(typical):
            raise UsageError(f"--candidates {e}: the effect has no typical value to design for")
        out.append(Candidate(e, params, typical))
    return out


def _rate_and_marker(dataset: Dataset) -> tuple[float, tuple[float, float]]:
    runs = dataset.identify
    rate = float(np.median([1.0 / np.median(np.diff(e.t)) for e in runs]))
    return rate, tuple(float(v) for v in runs[0].marker)  # type: ignore[return-value]


def alternative(dataset: Dataset, base: Identification, c: Candidate) -> tuple[dict[str, float], str | None]:
    """The baseline fitted with the candidate held at its typical value: where the criterion is linearised.

    Returns its baseline values, or the baseline fit's and a warning when that fit fails.
    """
    alt = base.variant(fix=dict(base.fix) | dict(zip(c.parameters, c.typical)), start=dict(base.params_), verbose=False)
    try:
        alt.fit(dataset, base.model_)
    except FitError as exc:
        return dict(
            base.params_
        ), f"{c.effect}: the fit with it at its typical value failed ({exc}); linearised at the baseline"
    return dict(alt.params_), None


def _measured_block(base: Identification, c: Candidate, at: dict[str, float], kappa: float) -> tuple[Block, float]:
    """The measured runs' block under the alternative, and n_eff of its residual."""
    j0, je, r = columns(base, base.setups_, c, at)
    sigma = kappa * np.concatenate([speed_noise(s) for s in base.setups_])
    groups, rates = blocks(base.setups_)
    w = np.concatenate([s.weights for s in base.setups_])
    return Block(j0, {c.effect: je}, w, sigma, r), effective_samples(r, groups, rates)


def _planned_blocks(
    base: Identification, ok: list[Probe], c: Candidate, at: dict[str, float], sigma_pos: float
) -> list[Block]:
    """One block per feasible gait; a planned run has no residual, its noise is sigma_pos |D_i|."""
    setups = [p.setup for p in ok]
    j0, je, _ = columns(base, setups, c, at)
    out, start = [], 0
    for s in setups:
        part = slice(start, start + s.v_meas.size)
        start = part.stop
        out.append(Block(j0[part], {c.effect: je[part]}, s.weights, sigma_pos * row_norm(s)))
    return out


def _kappa(base: Identification) -> float:
    """Measured error over the noise floor, at least 1: the residual is noise and what the model misses."""
    return max(base.error_percent_ / max(base.noise_floor_percent_, 1e-12), 1.0)


def _baseline(
    dataset: Dataset, fit_params: dict[str, float] | None, verbose: bool, step: float | None, tol: float
) -> Identification:
    base = Identification(verbose=verbose, step=step, step_tol=tol)
    return base.fit(dataset) if fit_params is None else base.evaluate(dataset, fit_params)


def _box(base: Identification, at: dict[str, float]) -> Box:
    """The re-tuning's room: each baseline parameter's fit bounds less its value ``at``."""
    info = base.check(base.model_)
    lo = np.array([info[n].lower - at[n] for n in base.names_])
    hi = np.array([info[n].upper - at[n] for n in base.names_])
    return Box(np.minimum(lo, 0.0), np.maximum(hi, 0.0))


@dataclass(frozen=True, eq=False)
class _View:
    """One candidate's linear view: measured block, a block per feasible gait, n_eff, the box."""

    candidate: Candidate
    measured: Block
    planned: list[Block]
    n_eff: float
    box: Box

    def predict(self, chosen: list[int], extra: int | None = None) -> Prediction:
        picks = chosen + ([extra] if extra is not None else [])
        blocks = [self.measured] + [self.planned[k] for k in picks]
        n0 = self.measured.w.size
        n_new = sum(b.w.size for b in blocks[1:])
        rho = self.n_eff / n0
        return predict(blocks, self.candidate, self.n_eff + rho * n_new, n0 + n_new, self.box)


def _greedy(views: list[_View], n_gaits: int, budget: int) -> list[tuple[int, dict[str, Prediction]]]:
    """Add ``budget`` runs one at a time, each the gait with the best capped T-criterion."""
    targets = [target_noncentrality(v.candidate.k) for v in views]

    def predict(chosen: list[int], g: int) -> dict[str, Prediction]:
        return {v.candidate.effect: v.predict(chosen, g) for v in views}

    return add_greedily(predict, n_gaits, budget, lambda preds: score(list(preds.values()), targets))


def _suggestions(
    picked: list[tuple[Probe, dict[str, Prediction]]], taken: list[float], heading_matters: bool, duration: float
) -> list[Suggestion]:
    """The picked gaits as runs; where the heading does not matter, each is spread from those ``taken``."""
    runs = []
    for p, preds in picked:
        g = p.gait
        if not heading_matters:
            g = Gait(g.frequency_hz, g.amplitude_m, g.bias_rad, spread_heading(taken))
        taken = [*taken, g.heading0_rad]
        runs.append(Suggestion(g, duration, p.peak_torque_nm, p.peak_power_w, preds))
    return runs


def asked_coefficients(names: list[str] | None, free: list[str]) -> list[str] | None:
    """The baseline coefficients ``names`` asks runs for, or None when it asks for effects (or nothing)."""
    if names is None:
        return None
    mine = [n for n in names if n in free]
    if not mine:
        return None
    if len(mine) < len(names):
        other = next(n for n in names if n not in free)
        raise UsageError(
            f"--candidates {','.join(names)}: {mine[0]} is a baseline coefficient and {other} is not; "
            "design for effects and for coefficients in separate runs"
        )
    return list(dict.fromkeys(mine))


def _effect_design(
    dataset: Dataset,
    base: Identification,
    cands: list[Candidate],
    ok: list[Probe],
    kappa: float,
    sigma_pos: float,
    budget: int,
) -> tuple[dict[str, Prediction], list[tuple[int, dict[str, Prediction]]], list[str], dict[str, dict[str, float]]]:
    """Predictions now, the greedy picks, warnings and each candidate's alternative fit (T-optimal)."""
    views, warnings, alts = [], [], {}
    for c in cands:
        at, warning = alternative(dataset, base, c)
        warnings += [warning] if warning else []
        alts[c.effect] = at
        measured, n_eff = _measured_block(base, c, at, kappa)
        views.append(_View(c, measured, _planned_blocks(base, ok, c, at, sigma_pos), n_eff, _box(base, at)))
    now = {v.candidate.effect: v.predict([]) for v in views}
    return now, _greedy(views, len(ok), budget), warnings, alts


def design(
    dataset: Dataset,
    fit_params: dict[str, float] | None = None,
    candidates: list[str] | None = None,
    budget: int = 3,
    duration: float = 30.0,
    limits: ServoLimits | None = None,
    gaits: list[Gait] | None = None,
    step: float | None = None,
    tol: float = DEFAULT_TOL,
    verbose: bool = False,
) -> Design:
    """Suggest ``budget`` runs of ``duration`` s that best separate each candidate from a re-tuning.

    Candidates that are free baseline parameters (``c_f3``) instead get the runs that would most
    narrow their intervals (coefficients.py); effects and coefficients are designed for apart.
    """
    limits = limits or ServoLimits()
    base = _baseline(dataset, fit_params, verbose, step, tol)
    model = base.model_
    coefficients = asked_coefficients(candidates, base.names_)
    tests = [] if coefficients is not None else score_tests(base, linearize(base))
    cands = resolve_candidates(model, candidates, tests) if coefficients is None else as_candidates(base, coefficients)
    kappa = _kappa(base)
    params = base.full_params()
    current = model.effects.get(CURRENT, ())
    heading_matters = any(c.effect == CURRENT for c in cands) or any(params.get(p, 0.0) for p in current)
    if gaits is None:
        gaits = grid(headings=HEADINGS if heading_matters else (0.0,))
    rate, marker = _rate_and_marker(dataset)
    if verbose:
        sys.stderr.write(f"design: probing {len(gaits)} gaits of {duration:g} s at {rate:g} Hz\n")
    probes = probe(model, gaits, params, duration, rate, marker, limits, step, tol)
    ok = [p for p in probes if p.feasible and p.setup is not None]
    if not ok:
        raise UsageError("design: no gait of the grid is within the servo limits; raise --max-torque or --max-power")
    sigma_pos = kappa * position_noise_of(base.setups_)
    if coefficients is not None:
        cview = coefficient_view(base, ok, coefficients, kappa, sigma_pos)
        now, chosen, warnings, alts = cview.predict([]), coefficient_greedy(cview, len(ok), budget), [], {}
    else:
        now, chosen, warnings, alts = _effect_design(dataset, base, cands, ok, kappa, sigma_pos, budget)
    picked = [(ok[g], preds) for g, preds in chosen]
    runs = _suggestions(picked, [float(e.heading0_rad) for e in dataset.identify], heading_matters, duration)
    return Design(
        candidates=cands,
        now=now,
        diagnosis_detection={t.effect: t.detection_probability for t in tests},
        runs=runs,
        gaits_probed=len(probes),
        gaits_refused=sum(not p.feasible for p in probes),
        limits=limits,
        noise={"position_noise_m": sigma_pos / kappa, "kappa": kappa, "rate_hz": rate},
        baseline=dict(base.params_),
        alternatives=alts,
        warnings=warnings,
        kind="effects" if coefficients is None else "coefficients",
    )
