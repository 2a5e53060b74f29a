"""What a fit writes: fit.json, the correlation matrix and the plots a person reads first; reading fit.json.

The files of one run are written into the staging folder of a claim on DIR
(werofi_cg.outputs) and published together, fit.json last, so DIR never holds a
half-written result, nor plots of an earlier run beside a new fit.json.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from werofi_cg.diagnose.floor import above_floor
from werofi_cg.errors import UsageError
from werofi_cg.json_input import read_json
from werofi_cg.outputs import claim

FIT_FILES = ("fit.json", "correlation.csv", "errors.png")


def plot_name(experiment: str) -> str:
    """The file of an experiment's plot; refused when the experiment's name cannot be part of a file name."""
    name = f"experiment_{experiment}.png"
    if Path(name).name != name or "\0" in name or name.startswith("."):
        raise UsageError(f"experiment name {experiment!r} cannot be part of a file name ({name!r})")
    return name


def fit_files(experiments: list[str]) -> list[str]:
    """Every file a fit of these experiments writes (for werofi_cg.outputs.claim's ``expected``)."""
    return [*FIT_FILES, *(plot_name(e) for e in experiments)]


def fit_record(fit: Any, model: dict[str, object] | None = None, warnings: tuple[str, ...] = ()) -> dict:
    """The fit.json content (see README: Identification).

    ``model`` records what the fit was made with (``--effects`` folders, effect files and
    the generated C's hash: ``cli.common.select_model``); ``warnings`` are the data set's
    (legal but suspicious input), listed before the fit's own.
    """
    unc = fit.uncertainty_
    record = {
        "parameters": dict(fit.params_),
        "ci95": {n: list(unc.ci95[n]) for n in fit.names_},
        "sigma": {n: float(s) for n, s in zip(fit.names_, unc.sigma)},
        "at_bound": list(unc.at_bound),
        "objective": fit.objective_value_,
        "objective_kind": fit.objective,
        "error_percent": fit.error_percent_,
        "noise_floor_percent": fit.noise_floor_percent_,
        "experiments": [
            {
                "name": e["name"],
                "role": e["role"],
                "error_percent": e["error_percent"],
                "noise_floor_percent": e["noise_floor_percent"],
            }
            for e in fit.experiments_
        ],
        "correlation": {"names": list(fit.names_), "matrix": unc.correlation.round(6).tolist()},
        "warnings": list(unc.warnings),
        "fixed": dict(fit.fix),
        "other_parameters": dict(fit.base),
        "solver": {
            "method": fit.solver,
            "status": fit.status_,
            "iterations": fit.iterations_,
            "seconds": round(fit.solve_seconds_, 3),
            "step": fit.step,
            "step_tol_m": fit.step_tol,
            "steps_s": {s.name: s.step for s in fit.setups_ + fit.validate_setups_},
            "step_error_m": {k: float(f"{v:.3g}") for k, v in fit.step_errors_.items()},
            "multistart": fit.multistart,
            "screened_points": fit.screened_,  # the multistart's screen (identify/starts.py)
            "best_start": fit.best_start_,  # 0: the given start; k: the k-th extra one
            "restarts": fit.restarts_,  # from a profile point below the first optimum (identify/intervals.py)
            "noise_bias": fit.noise_bias,
        },
    }
    record["warnings"] = [*warnings, *fit.step_warnings_, *record["warnings"]]
    if unc.kind or unc.why:  # which method made each interval, and why a linear one was not (to be) trusted
        record["interval_kind"] = {n: unc.kind.get(n, "linear") for n in fit.names_}
        record["linear_ci95"] = {n: list(unc.linear_ci95[n]) for n in fit.names_ if n in unc.linear_ci95}
        record["why_not_linear"] = dict(unc.why)
    power = getattr(fit, "servo_power_", None)
    if power is not None:  # the data have P1, P2 columns (identify/servo_loss.py)
        record["servo_loss"] = power.record
    if unc.bootstrap:  # --bootstrap N: how the "bootstrap" intervals were made
        record["bootstrap"] = dict(unc.bootstrap)
    if model is not None:
        record["model"] = dict(model) | {"effects_in_model": list(fit.model_.effects)}
    return record


def _plot_experiment(path: Path, e: dict, track: Any = None, loss: Any = None) -> None:
    """Speed and trajectory; below them both servos' power when the run has P columns."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from werofi_cg.report.servo_power import power_axes

    s = e["setup"]
    if track is None:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1.6, 1]})
    else:
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), gridspec_kw={"width_ratios": [1.6, 1]})
        (ax1, ax2), (ax3, ax4) = axes
        power_axes(ax3, track, loss, 0)
        power_axes(ax4, track, loss, 1)
    ax1.plot(s.t, s.v_meas, color="0.55", lw=1, label="measured")
    ax1.plot(s.t, e["v_sim"], color="C0", lw=1.2, label="simulated")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("resultant speed [m/s]")
    ax1.set_title(
        f"{e['name']} ({e['role']}): error {e['error_percent']:.2f}% (noise floor {e['noise_floor_percent']:.2f}%)"
    )
    ax1.legend(loc="lower right")
    ax2.plot(s.experiment.x, s.experiment.y, color="0.55", lw=1, label="measured")
    ax2.plot(e["pos_sim"][:, 0], e["pos_sim"][:, 1], color="C0", lw=1.2, label="simulated")
    ax2.plot(s.experiment.x[0], s.experiment.y[0], "ko", ms=4)
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title("marker trajectory")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_table(path: Path, fit) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [
        [e["name"], e["role"], f"{e['error_percent']:.2f}", f"{e['noise_floor_percent']:.2f}"] for e in fit.experiments_
    ]
    rows.append(["all identify", "", f"{fit.error_percent_:.2f}", f"{fit.noise_floor_percent_:.2f}"])
    fig, ax = plt.subplots(figsize=(6, 0.35 * len(rows) + 1.0))
    ax.axis("off")
    table = ax.table(
        cellText=rows, colLabels=["experiment", "role", "error [%]", "noise floor [%]"], loc="center", cellLoc="center"
    )
    table.scale(1, 1.3)
    ax.set_title("Speed error per experiment (Table IV style: mean |v_e - v_s| / mean v_e)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_fit_files(
    folder: Path, fit: Any, model: dict[str, object] | None = None, warnings: tuple[str, ...] = ()
) -> list[Path]:
    """Write fit.json, correlation.csv and the PNGs into ``folder`` (a claim's staging folder)."""
    folder = Path(folder)
    paths = []
    power = getattr(fit, "servo_power_", None)
    tracks = {} if power is None else {t.setup.name: t for t in power.tracks}
    for e in fit.experiments_:
        paths.append(folder / plot_name(e["name"]))
        _plot_experiment(paths[-1], e, tracks.get(e["name"]), None if power is None else power.loss)
    _plot_table(folder / "errors.png", fit)
    corr = fit.uncertainty_.correlation
    lines = ["," + ",".join(fit.names_)] + [
        f"{n}," + ",".join(f"{v:.6f}" for v in row) for n, row in zip(fit.names_, corr)
    ]
    (folder / "correlation.csv").write_text("\n".join(lines) + "\n")
    (folder / "fit.json").write_text(json.dumps(fit_record(fit, model, warnings), indent=1) + "\n")
    return [*paths, folder / "errors.png", folder / "correlation.csv", folder / "fit.json"]


def write_fit(out: Path, fit: Any, force: bool = False) -> list[Path]:
    """Write a fit's files into ``out`` as ``python -m werofi_cg.identify --out`` does; returns the paths."""
    with claim(out, "identify", force, fit_files([e["name"] for e in fit.experiments_])) as claimed:
        write_fit_files(claimed.staging, fit)
        return claimed.publish()


def summary(fit) -> str:
    """A short text summary of a fit for the terminal."""
    unc = fit.uncertainty_
    lines = [
        f"{fit.solver}: {fit.status_} in {fit.iterations_} iterations, {fit.solve_seconds_:.1f} s "
        f"(objective {fit.objective}: {fit.objective_value_:.6g})",
        "",
        f"{'parameter':10s} {'value':>10s}   95% interval",
    ]
    for n in fit.names_:
        lo, hi = unc.ci95[n]
        flag = "  (on a bound)" if n in unc.at_bound else ""
        lines.append(f"{n:10s} {fit.params_[n]:10.4f}   [{lo:.4f}, {hi:.4f}]{flag}")
    lines += ["", f"{'experiment':14s} {'role':9s} {'error %':>8s} {'floor %':>8s}"]
    for e in fit.experiments_:
        lines.append(f"{e['name']:14s} {e['role']:9s} {e['error_percent']:8.2f} {e['noise_floor_percent']:8.2f}")
    lines.append(f"{'all identify':14s} {'':9s} {fit.error_percent_:8.2f} {fit.noise_floor_percent_:8.2f}")
    power = getattr(fit, "servo_power_", None)
    if power is not None:
        from werofi_cg.report.servo_power import power_summary

        lines += ["", *power_summary(power.record)]
    if unc.warnings:
        lines += ["", "warnings:"] + [f"  - {w}" for w in unc.warnings]
    excess = fit.error_percent_ - fit.noise_floor_percent_
    lines += [
        "",
        f"error above the noise floor: {excess:+.2f} points"
        + (
            " -- the model may miss an effect (python -m werofi_cg.diagnose)"
            if above_floor(fit.error_percent_, fit.noise_floor_percent_)
            else ""
        ),
    ]
    return "\n".join(lines)


def _number(path: Path, section: str, key: str, value: object) -> float:
    # bool is an int to Python, but true is no coefficient; NaN and Infinity are JSON to Python only.
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise UsageError(f"--fit {path}: {section}.{key} must be a finite number, got {json.dumps(value)}")
    return float(value)


def read_fit(path: Path) -> dict[str, dict[str, float]]:
    """The parameter tables of a fit.json (parameters, fixed, other_parameters), each value checked.

    Any malformed file (not a file, not UTF-8 JSON, not an object, 'parameters' missing,
    a value that is not a finite number) is a UsageError naming the file and key.
    """
    path = Path(path)
    data = read_json(path, "--fit")  # one line for what is no JSON file, too deep or with huge integers
    if not isinstance(data, dict):
        raise UsageError(f"--fit {path}: expected a JSON object with 'parameters', got a {type(data).__name__}")
    if not isinstance(data.get("parameters"), dict) or not data["parameters"]:
        raise UsageError(f"--fit {path}: key 'parameters' missing, empty or not an object")
    tables = {}
    for section in ("parameters", "fixed", "other_parameters"):
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise UsageError(f"--fit {path}: key '{section}' must be an object of parameter values")
        tables[section] = {str(k): _number(path, section, k, v) for k, v in table.items()}
    return tables


def load_fit(path: Path, model: Any = None) -> dict[str, float]:
    """The baseline parameters of a fit.json (for diagnose --fit), checked against the model.

    diagnose evaluates the baseline model (the eight of MODEL.md Sec. 4), so a file is
    refused (UsageError naming file and key) when it names a parameter the model lacks,
    holds a baseline value outside its bounds (it would be clipped), or holds any other
    parameter at a value other than its default (it would be ignored).
    """
    from werofi_cg.identify.fit import BASELINE
    from werofi_cg.model.compiled import compiled

    path = Path(path)
    tables = read_fit(path)
    model = model or compiled()
    out: dict[str, float] = {}
    for section, table in tables.items():
        for key, value in table.items():
            info = model.param_info.get(key)
            where = f"--fit {path}: {section}.{key}"
            if info is None:
                raise UsageError(
                    f"{where}: the model in use has no such parameter; if an effect of yours defines it, "
                    "load it with --effects DIR"
                )
            if key in out and out[key] != value:
                raise UsageError(f"{where} = {value:g} contradicts {out[key]:g} given before in the file")
            if key in BASELINE:
                if not info.lower <= value <= info.upper:
                    raise UsageError(f"{where} = {value:g} is outside its bounds [{info.lower:g}, {info.upper:g}]")
            elif value != info.default:
                raise UsageError(
                    f"{where} = {value:g}: diagnose evaluates the baseline model ({', '.join(BASELINE)}) and "
                    f"would ignore it (default {info.default:g}); diagnose a fit without --free/--fix of it"
                )
            out[key] = value
    missing = [n for n in BASELINE if n not in out]
    if missing:
        raise UsageError(f"--fit {path}: 'parameters' lacks {', '.join(missing)}")
    return {n: out[n] for n in BASELINE}


__all__ = [
    "fit_files",
    "fit_record",
    "load_fit",
    "plot_name",
    "read_fit",
    "summary",
    "write_fit",
    "write_fit_files",
]
