"""``identify --compare OTHER_FIT.json``: this fit against another fit of the same data set.

For a user who added an effect by hand: fit with it, compare with the fit without it. The
other fit is evaluated on the data set at its own parameters (``Identification.evaluate``
with its free, fixed and other parameters, objective and RK4 step), so both are compared
on the same runs; the figures are report/comparison.py's, written as ``compare_*.png``
next to fit.json. The other fit is the model before, this one the model after.

The other fit is refused (a UsageError: one line, exit code 2) before any fit starts when
it cannot be a fit of this data set under the model in use:

- it names a parameter the model in use lacks (an effect that is not loaded);
- its runs (names and roles) are not this data set's, or it records none;
- a run's noise floor differs: the floor depends on the tracks alone, so these are other
  tracks under the same names;
- its recorded errors are not reproduced at its parameters: another model or step.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from werofi_cg.errors import UsageError
from werofi_cg.json_input import read_json
from werofi_cg.report.comparison import KINDS, Compared, Comparison, comparison_plots, comparison_sentences
from werofi_cg.report.fit_report import read_fit

if TYPE_CHECKING:
    from werofi_cg.identify.fit import Identification
    from werofi_cg.measurements.dataset import Dataset
    from werofi_cg.model.compiled import CompiledModel

COMPARE_FILES = tuple(f"compare_{kind}.png" for kind in KINDS)
FLOOR_RTOL = 1e-6  # the floor is a function of the tracks: equal to rounding on the same data
ERROR_RTOL = 1e-5  # the error at the same parameters, model and step: equal to the simulation's rounding


def _refuse(path: Path, why: str) -> UsageError:
    return UsageError(f"--compare {path}: {why}")


def _names(names: list[str]) -> str:
    shown = ", ".join(names[:4])
    return shown + (f" and {len(names) - 4} more" if len(names) > 4 else "")


def _read(path: Path) -> tuple[dict[str, dict[str, float]], dict[str, Any]]:
    """The parameter tables (fit_report.read_fit's checks) and the whole document."""
    try:
        tables = read_fit(path)
    except UsageError as exc:  # read_fit speaks of --fit
        raise UsageError(str(exc).replace("--fit ", "--compare ", 1)) from None
    return tables, read_json(path, "--compare")


def _recorded_runs(path: Path, data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The runs fit.json records, by name, each with a role and finite error and floor."""
    runs = data.get("experiments")
    if not isinstance(runs, list) or not runs:
        raise _refuse(path, "records no 'experiments', so it cannot be checked against this data set")
    out = {}
    for e in runs:
        ok = isinstance(e, dict) and isinstance(e.get("name"), str) and isinstance(e.get("role"), str)
        values = [e.get(k) for k in ("error_percent", "noise_floor_percent")] if ok else []
        if not ok or not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise _refuse(path, f"'experiments' entry {json.dumps(e)[:60]} lacks a name, role, error or floor")
        out[e["name"]] = e
    return out


def _check_runs(path: Path, recorded: dict[str, dict[str, Any]], dataset: Dataset) -> None:
    ours = {e.name: e.role for e in dataset.experiments}
    extra = [n for n in recorded if n not in ours]
    missing = [n for n in ours if n not in recorded]
    roles = [n for n in recorded if n in ours and recorded[n]["role"] != ours[n]]
    where = f"a fit of another data set than '{dataset.name}'"
    if extra or missing:
        parts = [f"it has runs {_names(extra)} that the data set lacks"] if extra else []
        parts += [f"it lacks the data set's runs {_names(missing)}"] if missing else []
        raise _refuse(path, f"{where}: {'; '.join(parts)}")
    if roles:
        n = roles[0]
        raise _refuse(path, f"{where}: run {n} is {recorded[n]['role']} there, {ours[n]} here")


def _check_reproduced(path: Path, recorded: dict[str, dict[str, Any]], fit: Identification, name: str) -> None:
    for e in fit.experiments_:
        theirs, ours = recorded[e["name"]]["noise_floor_percent"], e["noise_floor_percent"]
        if not math.isclose(theirs, ours, rel_tol=FLOOR_RTOL, abs_tol=1e-9):
            raise _refuse(
                path,
                f"a fit of another data set: run {e['name']}'s noise floor is {theirs:.4g}% there, "
                f"{ours:.4g}% in '{name}' (the floor depends on the tracks alone)",
            )
    for e in fit.experiments_:
        theirs, ours = recorded[e["name"]]["error_percent"], e["error_percent"]
        if not math.isclose(theirs, ours, rel_tol=ERROR_RTOL, abs_tol=1e-6):
            raise _refuse(
                path,
                f"its errors are not reproduced on '{name}' (run {e['name']}: {theirs:.4f}% recorded, "
                f"{ours:.4f}% here); it was made with another model or RK4 step",
            )


def evaluate_other(path: str | Path, dataset: Dataset, model: CompiledModel) -> Identification:
    """OTHER_FIT.json evaluated on ``dataset``; refused as the module docstring says."""
    from werofi_cg.identify.fit import BASELINE, Identification
    from werofi_cg.identify.options import OBJECTIVES

    path = Path(path)
    tables, data = _read(path)
    for table in tables.values():
        for key in table:
            if key not in model.param_info:
                raise _refuse(
                    path, f"names {key}, a parameter the model in use lacks; load its effect with --effects DIR"
                )
    recorded = _recorded_runs(path, data)
    _check_runs(path, recorded, dataset)
    solver = data.get("solver") if isinstance(data.get("solver"), dict) else {}
    step = solver.get("step", 1 / 300)  # fits before the tolerance-controlled step had one step for all
    pinned = solver.get("steps_s") if step is None else {}
    if step is None and not (
        isinstance(pinned, dict)
        and all(
            not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v) and v > 0
            for v in pinned.values()
        )
    ):
        raise _refuse(path, "solver.steps_s must map each experiment to a positive step when solver.step is null")
    if step is not None and (
        isinstance(step, bool) or not isinstance(step, int | float) or not (math.isfinite(step) and step > 0)
    ):
        raise _refuse(path, f"solver.step must be a positive number, got {json.dumps(step)}")
    objective = data.get("objective_kind", "l1")
    params = tables["parameters"]
    try:
        fit = Identification(
            extra_free=[n for n in params if n not in BASELINE],
            fix=tables["fixed"],
            base=tables["other_parameters"],
            step=None if step is None else float(step),
            experiment_steps={str(k): float(v) for k, v in pinned.items()},
            objective=objective if objective in OBJECTIVES else "l1",
            verbose=False,
        )
        fit.evaluate(dataset, params, model)
    except (UsageError, ValueError) as exc:
        raise _refuse(path, str(exc)) from None
    _check_reproduced(path, recorded, fit, dataset.name)
    return fit


def describe(fit: Identification, model: CompiledModel) -> str:
    """A fit's short name: 'baseline', or '+ ' and the effects (or parameters) it frees beyond it."""
    from werofi_cg.identify.fit import BASELINE

    extras = [n for n in fit.names_ if n not in BASELINE]
    if not extras:
        return "baseline"
    effects = [e for e, names in model.effects.items() if any(n in extras for n in names)]
    covered = {n for e in effects for n in model.effects[e]}
    return "+ " + ", ".join(effects + [n for n in extras if n not in covered])


def _change(before: Identification, after: Identification, model: CompiledModel) -> str:
    """What the fit after frees that the one before does not (or the other way round), for titles."""
    added = [n for n in after.names_ if n not in before.names_]
    removed = [n for n in before.names_ if n not in after.names_]
    names = added or removed
    if not names:
        return "this fit's parameters"
    effects = [e for e, ps in model.effects.items() if any(n in names for n in ps)]
    what = f"{', '.join(effects)} ({', '.join(names)})" if effects else ", ".join(names)
    return what if added else f"{what} removed"


def fit_comparison(other: Identification, fit: Identification, model: CompiledModel) -> Comparison:
    """The other fit (before) against this one (after), with Delta AIC for the parameters this one adds."""
    from werofi_cg.diagnose.ranking import delta_aic

    before, after = describe(other, model), describe(fit, model)
    if before == after:
        before, after = f"{before} (other fit)", f"{after} (this fit)"
    k = len(fit.names_) - len(other.names_)
    return Comparison(
        (Compared(before, other), Compared(after, fit, delta_aic(other, fit, k))),
        _change(other, fit, model),
        param_info=model.param_info,
    )


def write_comparison(folder: Path, other: Identification, fit: Identification, model: CompiledModel) -> list[str]:
    """Write compare_*.png (``fit_comparison``) into ``folder``, identify's staging folder; what they show, in words."""
    comparison = fit_comparison(other, fit, model)
    comparison_plots(comparison, folder, "compare")
    return comparison_sentences(comparison)


__all__ = ["COMPARE_FILES", "describe", "evaluate_other", "fit_comparison", "write_comparison"]
