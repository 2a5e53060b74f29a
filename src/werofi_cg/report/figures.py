"""The failure figures: one PNG per test of a failure analysis (diagnose/analysis.py).

Bare matplotlib Figures with their own Agg canvas (no pyplot state, no global backend
switch); each is laid out and written atomically by ``_save``.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.diagnose.analysis import VARIABLES, FailureAnalysis
from werofi_cg.diagnose.residuals import ExperimentResidual, check_records
from werofi_cg.diagnose.statistics import STARTUP_S
from werofi_cg.diagnose.tailbeat import HARMONIC_P, PHASE_BINS


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path, title: str | None = None) -> Path:
    """Lay out (under ``title``) and write ``fig`` atomically to ``path``."""
    if title is not None:
        fig.suptitle(title)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=100, format="png")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _label_panel(ax: Any, xlabel: str, ylabel: str) -> None:
    """Axis labels of one small panel in a grid of experiments."""
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)


def _grid(n: int, cols: int = 3) -> tuple[int, int]:
    cols = max(1, min(cols, n))
    return math.ceil(n / cols), cols


def _plot_errors(a: FailureAnalysis, path: Path) -> Path:
    ex = a.experiments
    fig = _figure(8, 0.35 * len(ex) + 1.6)
    ax = fig.add_subplot()
    y = np.arange(len(ex))[::-1]
    colors = ["C0" if e.role == "identify" else "C1" for e in ex]
    ax.barh(y, [e.error_percent for e in ex], color=colors, height=0.6)
    ax.plot([e.noise_floor_percent for e in ex], y, "k|", ms=14, mew=2, label="noise floor")
    ax.set_yticks(y, [e.name for e in ex])
    ax.set_xlabel("speed error [%]")
    ax.set_title("Error (bars; blue identify, orange validate) against the noise floor (ticks)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    return _save(fig, path)


def _plot_trends(a: FailureAnalysis, path: Path) -> Path:
    ex = a.experiments
    fig = _figure(10, 7)
    for k, (key, tr) in enumerate(a.trends.variables().items()):
        label, unit = VARIABLES[key]
        ax = fig.add_subplot(2, 2, k + 1)
        for role, mk in (("identify", "o"), ("validate", "s")):
            pts = [(getattr(e, key), e.excess_points) for e in ex if e.role == role and getattr(e, key) is not None]
            if pts:
                ax.plot(*zip(*pts), mk, label=role, color="C0" if role == "identify" else "C1")
        if tr.varied and tr.slope is not None:
            known = [getattr(e, key) for e in ex if getattr(e, key) is not None]
            xs = np.linspace(min(known), max(known), 2)
            ax.plot(xs, tr.intercept + tr.slope * xs, "r-" if tr.significant else "k--", lw=1)
            tt = f", {tr.t:+.1f} SE" if tr.t is not None else ""
            sig = " (significant)" if tr.significant else ""
            ax.set_title(f"{label}: slope {tr.slope:+.3g} /{unit}{tt}{sig}", fontsize=10)
        else:
            ax.set_title(f"{label}: not varied", fontsize=10)
        ax.axhline(0, color="0.7", lw=0.8)
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("error - noise floor [points]")
        if k == 0:
            ax.legend(fontsize=8)
    return _save(fig, path)


def _plot_residuals(recs: Sequence[ExperimentResidual], path: Path) -> Path:
    rows, cols = _grid(len(recs))
    fig = _figure(4.2 * cols, 2.5 * rows)
    for k, rec in enumerate(recs):
        ax = fig.add_subplot(rows, cols, k + 1)
        t, r, s = rec.t, rec.residual, rec.speed_noise
        ax.fill_between(t, -2 * s, 2 * s, color="0.85", lw=0, label="±2 std noise")
        ax.plot(t, r, lw=0.6, color="C0")
        ax.axvspan(t[0], min(STARTUP_S, t[-1]), color="C3", alpha=0.08, lw=0)
        for g0, g1 in rec.gaps:  # no samples there: the track and the residual are not compared
            ax.axvspan(g0, g1, color="C4", alpha=0.25, lw=0)
        after = t >= STARTUP_S
        if after.sum() > 10:  # scale to the tested part: the estimator's end rows are noisier
            lim = 1.15 * max(float(np.percentile(np.abs(r[after]), 99.5)), 2.5 * float(s[after].max()), 1e-9)
            ax.set_ylim(-lim, lim)
        ax.set_title(f"{rec.name} ({rec.role}, {rec.frequency_hz:g} Hz)", fontsize=9)
        _label_panel(ax, "t [s]", "r [m/s]")
    title = "Residual speed v_meas - v_sim (shaded red: start-up, not tested"
    title += "; violet: gaps in the track)" if any(rec.gaps for rec in recs) else ")"
    return _save(fig, path, title)


def _plot_phase(a: FailureAnalysis, path: Path) -> Path:
    ph = a.phase_average
    rows, cols = _grid(len(ph))
    fig = _figure(4.2 * cols, 2.5 * rows)
    for k, p in enumerate(ph):
        ax = fig.add_subplot(rows, cols, k + 1)
        if p.mean is not None:
            ax.errorbar(
                p.phase, p.mean, yerr=2 * p.se, fmt="o-", ms=3, lw=0.8, capsize=2, color="C3" if p.significant else "C0"
            )
            ax.axhline(0, color="0.6", lw=0.8)
        title = p.name
        if p.ratio is not None:
            title += f": {p.ratio:.1f} x noise" + (" (significant)" if p.significant else "")
        elif p.skipped is not None:
            title += " (skipped)"
        ax.set_title(title, fontsize=9)
        _label_panel(ax, "tail-beat phase", "r [m/s]")
    return _save(
        fig, path, f"Residual averaged over the tail-beat phase ({PHASE_BINS} bins, ±2 SE, after {STARTUP_S:g} s)"
    )


def _plot_harmonics(a: FailureAnalysis, path: Path) -> Path:
    hs = a.harmonics.experiments
    orders = list(a.harmonics.orders)
    z = np.full((len(hs), len(orders)), np.nan)
    sig = np.zeros_like(z, dtype=bool)
    for i, h in enumerate(hs):
        for o in h.orders:
            if o.z is not None:
                j = orders.index(o.k)
                z[i, j], sig[i, j] = o.z, o.significant
    fig = _figure(1.1 * len(orders) + 3, 0.4 * len(hs) + 1.8)
    ax = fig.add_subplot()
    vmax = max(float(np.nanmax(z)) if np.isfinite(z).any() else 1.0, 6.0)
    im = ax.imshow(np.nan_to_num(z, nan=0.0), cmap="Reds", vmin=0, vmax=vmax, aspect="auto")
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            known = np.isfinite(z[i, j])
            txt = f"{z[i, j]:.1f}" + ("*" if sig[i, j] else "") if known else "-"
            color = "white" if known and z[i, j] > 0.6 * vmax else "black"
            ax.text(j, i, txt, ha="center", va="center", fontsize=8, color=color)
    ax.set_xticks(range(len(orders)), [f"{k} f" for k in orders])
    ax.set_yticks(range(len(hs)), [h.name for h in hs])
    ax.set_title(
        f"Residual at harmonics of the beat frequency: z = amplitude / noise (* p < {HARMONIC_P:g})", fontsize=10
    )
    fig.colorbar(im, ax=ax, label="z")
    return _save(fig, path)


def _plot_whiteness(a: FailureAnalysis, path: Path) -> Path:
    ws = a.whiteness.experiments
    rows, cols = _grid(len(ws))
    fig = _figure(4.2 * cols, 2.3 * rows)
    for k, w in enumerate(ws):
        ax = fig.add_subplot(rows, cols, k + 1)
        if w.acf is not None:
            lags = np.arange(1, len(w.acf) + 1) * w.step_s
            ax.bar(lags, w.acf, width=0.6 * w.step_s, color="C0" if w.white else "C3")
            band = 1.96 / math.sqrt(w.n)
            ax.axhline(band, color="0.5", ls="--", lw=0.8)
            ax.axhline(-band, color="0.5", ls="--", lw=0.8)
            ax.set_title(f"{w.name}: p = {w.p:.2g}" + (" (white)" if w.white else " (not white)"), fontsize=9)
        else:
            ax.set_title(f"{w.name} (skipped)", fontsize=9)
        ax.axhline(0, color="0.6", lw=0.8)
        _label_panel(ax, "lag [s]", "autocorrelation")
    return _save(fig, path, "Autocorrelation of the decimated residual after start-up (dashed: ±1.96/sqrt(n))")


def _plot_turns(a: FailureAnalysis, recs: Sequence[ExperimentResidual], path: Path) -> Path:
    by_name = {r.name: r for r in recs}
    turns = [t for t in a.turns if t.skipped is None]
    rows, cols = _grid(len(turns), 2)
    fig = _figure(5 * cols, 4.5 * rows)
    circle = np.linspace(0, 2 * math.pi, 200)
    for k, tr in enumerate(turns):
        rec = by_name[tr.name]
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.plot(rec.x, rec.y, color="0.5", lw=1, label="measured")
        ax.plot(rec.x_sim, rec.y_sim, color="C0", lw=1, label="simulated")
        for (cx, cy), rad, col in ((tr.center_meas, tr.radius_meas_m, "0.3"), (tr.center_sim, tr.radius_sim_m, "C0")):
            ax.plot(cx + rad * np.cos(circle), cy + rad * np.sin(circle), ls=":", color=col, lw=0.8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(
            f"{tr.name}: R {tr.radius_sim_m:.3g} m sim, {tr.radius_meas_m:.3g} m meas "
            f"({tr.radius_error_percent:+.1f}%)",
            fontsize=9,
        )
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=8)
    return _save(fig, path, "Turns: marker tracks and fitted circles (dotted)")


def plots(
    analysis: FailureAnalysis, records: Sequence[ExperimentResidual | Mapping[str, Any]], outdir: Path
) -> list[Path]:
    """Write the figures of an analysis as PNG files into ``outdir`` (created if missing).

    Files: failure_errors, failure_trends, failure_residuals, failure_phase,
    failure_harmonics, failure_whiteness and, if there are turns, failure_turns (.png),
    each written to a temporary file and moved into place.

    Returns
    -------
    list of pathlib.Path
        The files written, in that order.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    recs = check_records(records)
    paths = [
        _plot_errors(analysis, outdir / "failure_errors.png"),
        _plot_trends(analysis, outdir / "failure_trends.png"),
        _plot_residuals(recs, outdir / "failure_residuals.png"),
        _plot_phase(analysis, outdir / "failure_phase.png"),
        _plot_harmonics(analysis, outdir / "failure_harmonics.png"),
        _plot_whiteness(analysis, outdir / "failure_whiteness.png"),
    ]
    if any(t.skipped is None for t in analysis.turns):
        paths.append(_plot_turns(analysis, recs, outdir / "failure_turns.png"))
    return paths


__all__ = ["plots"]
