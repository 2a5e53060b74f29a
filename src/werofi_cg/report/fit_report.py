"""What a fit writes: fit.json, the correlation matrix and the plots a person reads first.

All files of one run are written into a temporary folder beside DIR and moved in,
fit.json last, so DIR never holds a half-written result.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from werofi_cg.errors import UsageError


def check_out(out: Path, force: bool, name: str = "fit.json") -> Path:
    """Refuse early: an existing DIR/name without --force, or a folder that cannot be written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    parent = out if out.exists() else out.parent
    if not parent.exists():
        raise UsageError(f"--out {out}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"--out {out}: folder {parent} is not writable")
    if (out / name).exists() and not force:
        raise UsageError(f"--out {out}: {out / name} exists; pass --force to overwrite it")
    return out


def fit_record(fit) -> dict:
    """The fit.json content (see README: Identification)."""
    unc = fit.uncertainty_
    return {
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
            "multistart": fit.multistart,
        },
    }


def _plot_experiment(path: Path, e: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = e["setup"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1.6, 1]})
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


def write_fit(out: Path, fit, force: bool) -> list[Path]:
    """Write fit.json, correlation.csv and the PNGs into ``out`` atomically; returns the paths."""
    out = check_out(out, force)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".fit-"))
    try:
        names = []
        for e in fit.experiments_:
            name = f"experiment_{e['name']}.png"
            _plot_experiment(tmp / name, e)
            names.append(name)
        _plot_table(tmp / "errors.png", fit)
        names.append("errors.png")
        corr = fit.uncertainty_.correlation
        lines = ["," + ",".join(fit.names_)] + [
            f"{n}," + ",".join(f"{v:.6f}" for v in row) for n, row in zip(fit.names_, corr)
        ]
        (tmp / "correlation.csv").write_text("\n".join(lines) + "\n")
        names.append("correlation.csv")
        (tmp / "fit.json").write_text(json.dumps(fit_record(fit), indent=1) + "\n")
        names.append("fit.json")  # last: its presence means the rest is complete
        for name in names:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / n for n in names]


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
    if unc.warnings:
        lines += ["", "warnings:"] + [f"  - {w}" for w in unc.warnings]
    excess = fit.error_percent_ - fit.noise_floor_percent_
    lines += [
        "",
        f"error above the noise floor: {excess:+.2f} points"
        + (" -- the model may miss an effect (python -m werofi_cg.diagnose)" if excess > 0.25 else ""),
    ]
    return "\n".join(lines)


def load_fit(path: Path) -> dict:
    """Read a fit.json (for diagnose --fit)."""
    path = Path(path)
    if not path.exists():
        raise UsageError(f"--fit {path}: no such file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UsageError(f"--fit {path} line {exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data.get("parameters"), dict):
        raise UsageError(f"--fit {path}: key 'parameters' missing or not a table")
    return (
        {k: float(v) for k, v in data["parameters"].items()}
        | {k: float(v) for k, v in data.get("fixed", {}).items()}
        | {k: float(v) for k, v in data.get("other_parameters", {}).items()}
    )


__all__ = ["check_out", "fit_record", "load_fit", "summary", "write_fit", "np"]
