"""Confirming refits: the baseline refitted with a candidate effect freed, and the diagnosis record.

``diagnose`` fits (or evaluates) the baseline, ranks the library's effects (ranking.py) and
refits the best candidates; ``best`` and ``unexplained`` follow the rules in the README,
with "above the noise floor" as floor.py decides.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

import numpy as np

from werofi_cg.diagnose.floor import above_floor
from werofi_cg.diagnose.ranking import SIGNIFICANT_DAIC, ScoreTest, delta_aic, linearize, score_tests
from werofi_cg.diagnose.record import Diagnosis, RankingRow
from werofi_cg.diagnose.residuals import ExperimentResidual
from werofi_cg.identify.fit import FitError, Identification
from werofi_cg.identify.runs import speed_noise
from werofi_cg.measurements.dataset import Dataset

EXPLAINS = 0.5  # a candidate must remove at least half of the excess error
REFIT_P = 0.01  # a candidate without predicted gain is still refitted when its score is this significant
REPOLISH_GAIN = 1e-4  # a baseline refit counts as a deeper optimum when its objective is this much lower


@dataclass(frozen=True)
class Refit:
    """The baseline refitted with one effect's parameters freed."""

    fit: Identification
    delta_aic: float  # against the baseline


def _records(fit: Identification) -> list[ExperimentResidual]:
    """Per-experiment residuals for the failure analysis (analysis.py)."""
    model = fit.model_
    theta = model.state_names.index("Theta")  # the head heading
    out = []
    for e in fit.experiments_:
        s = e["setup"]
        p = s.p.copy()
        for n, v in fit.params_.items():
            p[model.index(n)] = v
        traj, _ = model.simulate_steps(s.x0, p, s.step, s.n_steps)
        states = s.sample @ np.vstack([s.x0, traj])
        exp = s.experiment
        t0 = float(exp.t0_s)
        out.append(
            ExperimentResidual(
                name=e["name"],
                role=e["role"],
                frequency_hz=exp.frequency_hz,
                amplitude_m=exp.amplitude_m,
                bias_rad=exp.bias_rad,
                heading0_rad=exp.heading0_rad,
                error_percent=e["error_percent"],
                noise_floor_percent=e["noise_floor_percent"],
                t=np.asarray(s.t, dtype=float) - t0,  # time since the CPG started
                v_meas=s.v_meas,
                v_sim=e["v_sim"],
                x=np.asarray(exp.x),
                y=np.asarray(exp.y),
                x_sim=e["pos_sim"][:, 0],
                y_sim=e["pos_sim"][:, 1],
                theta_sim=states[:, theta],
                speed_noise=speed_noise(s),
                gaps=tuple((a - t0, b - t0) for a, b in getattr(s, "gaps", ())),
            )
        )
    return out


def refit_with(base: Identification, dataset: Dataset, entry: ScoreTest) -> Refit:
    """The baseline refitted with ``entry``'s effect parameters freed, from the baseline and the score
    test's predicted step; its Delta AIC against the baseline."""
    model = base.model_
    start = {}
    for n, v in (base.params_ | entry.predicted_parameters).items():  # the step overrides the baseline
        info = model.param_info[n]
        start[n] = min(max(v, info.lower), info.upper)
    fit = base.variant(entry.parameters_tested, start=start)
    fit.fit(dataset)
    return Refit(fit, delta_aic(base, fit, len(entry.parameters_tested)))


def _row(
    entry: ScoreTest, before: float, excess: float, base: Identification, refit: Refit | None, error: str | None
) -> RankingRow:
    """The ranking row of one effect; ``explains_half_the_excess`` only for a refit."""
    scores = {
        "score_statistic": entry.score_statistic,
        "p_value": entry.p_value,
        "unmimicable_share": entry.unmimicable_share,
        "distinguishable": entry.distinguishable,
        "typical_score": entry.typical_score,
        "typical_delta_aic": entry.typical_delta_aic,
        "detection_probability": entry.detection_probability,
        "absorbed_by": entry.absorbed_by,
        "absorbed_bias": entry.absorbed_bias,
        "would_show_it": entry.would_show_it,
        "typical": entry.typical,
        "refit_error": error,
    }
    if refit is None:
        return RankingRow(
            entry.effect,
            entry.predicted_gain,
            before,
            entry.predicted_error_percent,
            refitted=False,
            parameters=entry.predicted_parameters,
            ci95={},
            delta_aic=None,
            **scores,
        )
    f, names = refit.fit, entry.parameters_tested
    return RankingRow(
        entry.effect,
        entry.predicted_gain,
        before,
        f.error_percent_,
        refitted=True,
        parameters={n: f.params_[n] for n in names},
        ci95={n: list(f.uncertainty_.ci95[n]) for n in names},
        delta_aic=refit.delta_aic,
        baseline_after={n: f.params_[n] for n in base.names_},
        explains_half_the_excess=bool((before - f.error_percent_) >= EXPLAINS * excess if excess > 0 else False),
        **scores,
    )


def _repolished(base: Identification, dataset: Dataset, refit: Identification) -> Identification | None:
    """The baseline (no effect) refitted from ``refit``'s baseline parameters, when it beats ``base``.

    A misspecified objective has several valleys. A refit that starts from the baseline may
    cross into a deeper one that the baseline alone reaches too; its gain is then the
    baseline's local optimum, not the effect.
    """
    polished = base.variant(start={n: refit.params_[n] for n in base.names_}, verbose=False)
    try:
        polished.fit(dataset)
    except FitError:
        return None
    return polished if polished.objective_value_ < base.objective_value_ * (1 - REPOLISH_GAIN) else None


def _rank_and_refit(
    base: Identification, dataset: Dataset, ranking: list[ScoreTest], top: int, verbose: bool, significant: bool
) -> tuple[list[RankingRow], str | None, dict[str, Refit]]:
    """The ranking rows, the effect named best (or None) and the refits, by effect."""
    floor, before = base.noise_floor_percent_, base.error_percent_
    excess = before - floor
    rows, best, best_aic, refits = [], None, 0.0, {}
    for k, entry in enumerate(ranking):
        refit, error = None, None
        if k < top and (entry.predicted_gain > 0 or entry.p_value < REFIT_P):
            if verbose:
                sys.stderr.write(f"refitting with {entry.effect} ({', '.join(entry.parameters_tested)})\n")
            try:
                refit = refits[entry.effect] = refit_with(base, dataset, entry)
            except FitError as exc:
                error = str(exc)
        row = _row(entry, before, excess, base, refit, error)
        # Detection rests on significance over all samples (an effect much of which a re-tuning
        # absorbs may leave the error at the floor); where the error is clearly above the floor,
        # the named effect must also account for at least half of that excess.
        if (
            row.delta_aic is not None
            and row.delta_aic < SIGNIFICANT_DAIC
            and (row.explains_half_the_excess or not significant)
            and row.delta_aic < best_aic
        ):
            best, best_aic = entry.effect, row.delta_aic
        rows.append(row)
    return rows, best, refits


def diagnose(
    dataset: Dataset,
    fit_params: dict[str, float] | None = None,
    top: int = 3,
    verbose: bool = True,
    _polished: bool = False,
    **fit_options: object,
) -> tuple[Diagnosis, Identification, list[ExperimentResidual]]:
    """Fit (or evaluate), rank the library's effects, refit the best ``top``; the diagnosis record.

    Before an effect is named, the baseline is refitted from that refit's baseline parameters
    (``_repolished``); when that alone fits better, the diagnosis starts again from it, once.
    Returns the record, the baseline fit and its per-experiment residuals (for analysis.analyse).
    """
    base = Identification(verbose=verbose, **fit_options)
    if fit_params is None:
        base.fit(dataset)
    else:
        base.evaluate(dataset, fit_params)
    ranking = score_tests(base, linearize(base))
    floor, before = base.noise_floor_percent_, base.error_percent_
    excess = before - floor
    significant_excess = above_floor(before, floor)
    rows, best, refits = _rank_and_refit(base, dataset, ranking, top, verbose, significant_excess)
    polished = _repolished(base, dataset, refits[best].fit) if best is not None and not _polished else None
    if polished is not None:
        if verbose:
            sys.stderr.write(
                f"the baseline fit was a local optimum; {best}'s refit found a deeper one: re-diagnosing\n"
            )
        record, base2, recs = diagnose(dataset, polished.params_, top, verbose, True, **fit_options)
        note = (
            f"the first baseline fit stopped in a local optimum (error {before:.2f}%); refitted from the baseline "
            f"parameters of {best}'s refit, the baseline alone reached {polished.error_percent_:.2f}%, and the "
            "diagnosis was made from there"
        )
        return dataclasses.replace(record, baseline_note=note), base2, recs
    record = Diagnosis(
        ranking=rows,
        best=best,
        unexplained=bool(significant_excess and not any(r.explains_half_the_excess for r in rows)),
        noise_floor_percent=floor,
        error_percent=before,
        excess_percent_points=excess,
        at_bound=list(base.uncertainty_.at_bound),
        baseline=dict(base.params_),
    )
    return record, base, _records(base)


__all__ = ["EXPLAINS", "Diagnosis", "RankingRow", "Refit", "diagnose", "refit_with"]  # Diagnosis, RankingRow: record.py
