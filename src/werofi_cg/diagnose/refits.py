"""Confirming refits: the baseline refitted with a candidate effect freed, and the diagnosis record.

``diagnose`` fits (or evaluates) the baseline, ranks the library's effects (ranking.py) and
refits the best candidates; ``best`` and ``unexplained`` follow the rules in the README.
"""

from __future__ import annotations

import sys

import numpy as np

from werofi_cg.diagnose.ranking import SIGNIFICANT_DAIC, delta_aic, linearize, score_tests
from werofi_cg.identify.fit import FitError, Identification
from werofi_cg.identify.runs import speed_noise
from werofi_cg.measurements.dataset import Dataset

#: A fit this close to its noise floor has nothing left to explain.
EXCESS_REL = 0.05
EXPLAINS = 0.5  # a candidate must remove at least half of the excess error


def _records(fit: Identification) -> list[dict]:
    """Per-experiment records for the failure analysis (failure.py)."""
    model = fit.model_
    out = []
    for e in fit.experiments_:
        s = e["setup"]
        p = s.p.copy()
        for n, v in fit.params_.items():
            p[model.index(n)] = v
        traj, _ = model.simulate_steps(s.x0, p, s.step, s.n_steps)
        states = s.sample @ np.vstack([s.x0, traj])
        exp = s.experiment
        out.append(
            {
                "name": e["name"],
                "role": e["role"],
                "frequency_hz": exp.frequency_hz,
                "amplitude_m": exp.amplitude_m if exp.amplitude_m is not None else float("nan"),
                "bias_rad": exp.bias_rad,
                "heading0_rad": exp.heading0_rad,
                "t": np.asarray(s.t),
                "v_meas": s.v_meas,
                "v_sim": e["v_sim"],
                "x": np.asarray(exp.x),
                "y": np.asarray(exp.y),
                "x_sim": e["pos_sim"][:, 0],
                "y_sim": e["pos_sim"][:, 1],
                "theta_sim": states[:, 2],
                "error_percent": e["error_percent"],
                "noise_floor_percent": e["noise_floor_percent"],
                "speed_noise": speed_noise(s),
                "t0_s": exp.t0_s,
            }
        )
    return out


def refit_with(base: Identification, dataset: Dataset, entry: dict) -> dict:
    """The baseline refitted with ``entry``'s effect parameters freed, from the baseline and the score
    test's predicted step; its Delta AIC against the baseline."""
    model = base.model_
    params = entry["parameters_tested"]
    start = {}
    for n, v in base.params_.items():
        info = model.param_info[n]
        start[n] = min(max(v, info.lower), info.upper)
    for n, v in entry["predicted_parameters"].items():
        info = model.param_info[n]
        start[n] = min(max(v, info.lower), info.upper)
    fit = Identification(
        extra_free=list(base.extra_free) + params,
        fix=base.fix,
        base=base.base,
        step=base.step,
        objective=base.objective,
        bounds=base.bounds,
        start=start,
        verbose=base.verbose,
        hessian=base.hessian,
    )
    fit.fit(dataset)
    return {"fit": fit, "delta_aic": delta_aic(base, fit, len(params))}


def diagnose(
    dataset: Dataset,
    fit_params: dict[str, float] | None = None,
    top: int = 3,
    verbose: bool = True,
    **fit_options: object,
) -> tuple[dict, Identification, list[dict]]:
    """Fit (or evaluate), rank the library's effects, refit the best ``top``; the diagnosis record."""
    base = Identification(verbose=verbose, **fit_options)
    if fit_params is None:
        base.fit(dataset)
    else:
        base.evaluate(dataset, fit_params)
    lin = linearize(base)
    ranking = score_tests(base, lin)
    floor = base.noise_floor_percent_
    before = base.error_percent_
    excess = before - floor
    significant_excess = excess > EXCESS_REL * floor
    entries, best, best_aic, any_explains = [], None, 0.0, False
    for k, entry in enumerate(ranking):
        refit = None
        if k < top and (entry["predicted_gain"] > 0 or entry["p_value"] < 0.01):
            if verbose:
                sys.stderr.write(f"refitting with {entry['effect']} ({', '.join(entry['parameters_tested'])})\n")
            try:
                refit = refit_with(base, dataset, entry)
            except FitError as exc:
                entry["refit_error"] = str(exc)
        row = {"effect": entry["effect"], "predicted_gain": entry["predicted_gain"], "error_before_percent": before}
        if refit is not None:
            f = refit["fit"]
            names = entry["parameters_tested"]
            row |= {
                "error_after_percent": f.error_percent_,
                "refitted": True,
                "parameters": {n: f.params_[n] for n in names},
                "ci95": {n: list(f.uncertainty_.ci95[n]) for n in names},
                "delta_aic": refit["delta_aic"],
                "baseline_after": {n: f.params_[n] for n in base.names_},
            }
            explained = (before - f.error_percent_) >= EXPLAINS * excess if excess > 0 else False
            row["explains_half_the_excess"] = bool(explained)
            any_explains |= explained
            # Detection rests on significance over all samples (an effect much of which a re-tuning
            # absorbs may leave the error at the floor); where the error is clearly above the floor,
            # the named effect must also account for at least half of that excess.
            if (
                refit["delta_aic"] < SIGNIFICANT_DAIC
                and (explained or not significant_excess)
                and refit["delta_aic"] < best_aic
            ):
                best, best_aic = entry["effect"], refit["delta_aic"]
        else:
            row |= {
                "error_after_percent": entry["predicted_error_percent"],
                "refitted": False,
                "parameters": entry["predicted_parameters"],
                "ci95": {},
                "delta_aic": None,
                "explains_half_the_excess": False,
            }
        row |= {
            k2: entry[k2]
            for k2 in (
                "score_statistic",
                "p_value",
                "unmimicable_share",
                "distinguishable",
                "typical_score",
                "typical_delta_aic",
                "detection_probability",
                "absorbed_by",
                "absorbed_bias",
                "would_show_it",
                "typical",
            )
        }
        if "refit_error" in entry:
            row["refit_error"] = entry["refit_error"]
        entries.append(row)
    record = {
        "ranking": entries,
        "best": best,
        "unexplained": bool(significant_excess and not any_explains),
        "noise_floor_percent": floor,
        "error_percent": before,
        "excess_percent_points": excess,
        "at_bound": list(base.uncertainty_.at_bound),
        "baseline": dict(base.params_),
    }
    return record, base, _records(base)
