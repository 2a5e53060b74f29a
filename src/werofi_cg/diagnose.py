"""``python -m werofi_cg.diagnose [DATASET] [--fit FIT.json] --out DIR``: where the model fails, and why.

Fits the baseline model first (or takes the parameters of --fit), then:

1. Where it fails: the error table, error against frequency, amplitude, bias and
   heading, residual speed over time, the residual over the tail-beat phase, its
   spectrum at harmonics of the beat frequency, a whiteness test, turning radius and
   heading-rate errors for turns, parameters stuck at bounds.
2. Which effect is missing: every effect of the library is scored at the fit (a
   Lagrange-multiplier test with CasADi's derivatives at the effect's parameters = 0,
   see ranking.py) and the most promising are refitted with their parameters freed:
   error before and after, the parameters with 95% intervals, Delta AIC.

Writes DIR/diagnosis.json, DIR/diagnosis.html (one self-contained page that says in
words what it sees) and the PNG plots.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from werofi_cg.cli import Parser, run
from werofi_cg.dataset import Dataset, load_dataset
from werofi_cg.errors import UsageError
from werofi_cg.experiment import speed_noise
from werofi_cg.fit import FitError, Identification
from werofi_cg.ranking import SIGNIFICANT_DAIC, delta_aic, linearize, score_tests
from werofi_cg.report import check_out, load_fit
from werofi_cg.synth import DEMO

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


def _sentences(record: dict) -> list[str]:
    out = []
    floor, err = record["noise_floor_percent"], record["error_percent"]
    if record["best"]:
        row = next(r for r in record["ranking"] if r["effect"] == record["best"])
        pars = ", ".join(
            f"{n} = {v:.4g} [{row['ci95'][n][0]:.4g}, {row['ci95'][n][1]:.4g}]" for n, v in row["parameters"].items()
        )
        out.append(
            f"The missing effect is most likely {record['best']}: adding it brings the error from "
            f"{err:.2f}% to {row['error_after_percent']:.2f}% (noise floor {floor:.2f}%), "
            f"Delta AIC {row['delta_aic']:.1f}; {pars}."
        )
        if record["excess_percent_points"] <= EXCESS_REL * floor:
            out.append(
                "The error was already near its noise floor: the evidence is the likelihood over all "
                "samples, not the error percentage; much of the effect was absorbed by re-tuned "
                "baseline parameters, which are biased without it (see baseline_after)."
            )
    elif record["unexplained"]:
        out.append(
            f"No effect of the library explains at least half of the excess error ({err:.2f}% against a "
            f"noise floor of {floor:.2f}%): the model misses something that is not in the library. "
            "The failure analysis above shows where the unexplained residual lives."
        )
    else:
        out.append(
            f"The fit is at its noise floor ({err:.2f}% against {floor:.2f}%): nothing is to be "
            "explained, and no effect is claimed."
        )
    for row in record["ranking"]:
        if not row["distinguishable"]:
            chance = f"a refit would confirm it with probability {row['detection_probability']:.2f}"
            if row["unmimicable_share"] < 0.5:
                absorbed = ", ".join(row["absorbed_by"]) or "the baseline parameters"
                why = (
                    f"this data cannot tell it from a re-tuning of {absorbed} (only "
                    f"{100 * row['unmimicable_share']:.1f}% of its signature is its own; {chance})"
                )
            else:
                why = (
                    f"its speed signature is too weak for this data's noise ({chance}, although "
                    f"{100 * row['unmimicable_share']:.0f}% of the signature is its own)"
                )
            out.append(f"{row['effect']}: at a typical value {why}; it would show in {row['would_show_it']}.")
    return out


def write_outputs(out: Path, record: dict, records: list[dict], base: Identification, force: bool) -> None:
    from werofi_cg import failure
    from werofi_cg.html_report import write_html

    out = check_out(out, force, "diagnosis.json")
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".diagnose-"))
    try:
        analysis = failure.analyse(records, record["at_bound"], record["error_percent"], record["noise_floor_percent"])
        figures = failure.plots(analysis, records, tmp)
        record = dict(record) | {"failure": analysis}
        ranking_rows = [
            [
                r["effect"],
                f"{r['predicted_gain']:+.2f}",
                f"{r['error_before_percent']:.2f}",
                f"{r['error_after_percent']:.2f}" + ("" if r["refitted"] else " (predicted)"),
                "-" if r["delta_aic"] is None else f"{r['delta_aic']:.1f}",
                ("yes" if r["distinguishable"] else "no") + f" ({r['detection_probability']:.2f})",
                ", ".join(r["absorbed_by"]) or "-",
            ]
            for r in record["ranking"]
        ]
        sections = [*failure.report_sections(analysis, figures), ("Which effect is missing", _sentences(record), [])]
        tables = failure.report_tables(analysis) | {
            "Which effect is missing": [
                [
                    "effect",
                    "predicted gain [pts]",
                    "error before [%]",
                    "error after [%]",
                    "Delta AIC",
                    "distinguishable (P detect)",
                    "absorbed by",
                ],
                *ranking_rows,
            ]
        }
        write_html(tmp / "diagnosis.html", "werofi_cg diagnosis", sections, tables)
        (tmp / "diagnosis.json").write_text(json.dumps(_jsonable(record), indent=1) + "\n")
        names = [f.name for f in figures] + ["diagnosis.html", "diagnosis.json"]
        for name in names:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _jsonable(obj: object) -> object:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def main(argv: list[str] | None = None) -> int:
    ap = Parser(
        prog="python -m werofi_cg.diagnose",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=__doc__.split("\n\n", 1)[1],
    )
    ap.add_argument("dataset", nargs="?", help="data set folder or dataset.toml (default: the bundled demo)")
    ap.add_argument("--fit", metavar="FIT.json", help="use these parameters instead of fitting first")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    ap.add_argument("--top", type=int, default=3, metavar="N", help="refit the N best candidates (default 3)")
    ap.add_argument("--step", type=float, default=1 / 300, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing DIR/diagnosis.json")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    if args.top < 0:
        raise UsageError("--top must be >= 0")
    out = check_out(Path(args.out), args.force, "diagnosis.json")
    dataset = load_dataset(args.dataset if args.dataset else DEMO)
    params = load_fit(Path(args.fit)) if args.fit else None
    try:
        record, base, records = diagnose(dataset, params, top=args.top, verbose=not args.quiet, step=args.step)
    except FitError as exc:
        sys.stderr.write(f"diagnose: error: {exc}\n")
        return 1
    write_outputs(out, record, records, base, args.force)
    for line in _sentences(record):
        print(line)
    print(f"\nwrote {out}/diagnosis.json and {out}/diagnosis.html")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
