"""The four before/after figures of a ``Comparison`` (report/compared.py), one PNG each.

Colours: the model before is orange, the best fit after blue, other fits after green and
purple; measured data black, noise grey. Residual speeds are in mm/s. Each figure is laid
out and written atomically by figures._save.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from werofi_cg.diagnose.statistics import STARTUP_S
from werofi_cg.diagnose.tailbeat import PHASE_BINS, PhaseAverage
from werofi_cg.report.compared import interval, moved, parameter_names
from werofi_cg.report.figures import _figure, _grid, _save

if TYPE_CHECKING:
    from werofi_cg.report.compared import Comparison, Run

COLORS = ("#e6711b", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b")
MEASURED = "0.1"
NOISE = "0.82"
ZOOM_BEATS = 3
MM = 1e3  # m/s -> mm/s
LABEL = {"bbox": {"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85}, "zorder": 5}


def _color(j: int) -> str:
    return COLORS[j % len(COLORS)]


# ----------------------------------------------------------------------------------------- errors
def _positions(runs: Sequence[Run]) -> tuple[np.ndarray, list[str], float | None]:
    """x of the 'all identify' group, then of each run, validate runs after a gap; the gap's x, if any."""
    xs, labels, x, split = [0.0], ["all identify"], 1.4, None
    for r in runs:
        if r.role == "validate" and split is None:
            split, x = x - 0.2, x + 0.4
        xs.append(x)
        labels.append(f"{r.name}\n{r.frequency_hz:g} Hz")
        x += 1.0
    return np.array(xs), labels, split


def plot_errors(c: Comparison, path: Path) -> Path:
    """Grouped bars: each run's error under every model, the noise floor as a black line."""
    first = list(c.before.runs.values())
    xs, labels, split = _positions(first)
    k = len(c.models)
    width = 0.8 / k
    fig = _figure(max(8.0, 0.32 * len(xs) * (k + 1) + 2.5), 5.0)
    ax = fig.add_subplot()
    top = 0.0
    for j, m in enumerate(c.models):
        errs = [m.fit.error_percent_] + [m.runs[r.name].error_percent for r in first]
        bx = xs + (j - (k - 1) / 2) * width
        ax.bar(bx, errs, width=0.95 * width, color=_color(j), label=m.legend, zorder=2)
        for xb, e in zip(bx, errs):
            ax.text(xb, e, f"{e:.1f}", ha="center", va="bottom", fontsize=6.5, rotation=90 if k > 2 else 0, **LABEL)
        top = max(top, *errs)
    floors = [c.before.fit.noise_floor_percent_] + [r.floor_percent for r in first]
    ax.hlines(floors, xs - 0.45, xs + 0.45, colors="k", lw=2.2, zorder=4, label="noise floor (the true model's error)")
    if split is not None:
        ax.axvspan(split, xs[-1] + 0.6, color="0.94", zorder=0, lw=0, label="held out (validate runs)")
    ax.axvline(0.7, color="0.6", lw=0.8)
    ax.set_xticks(xs, labels, fontsize=8)
    ax.set_xlim(-0.6, xs[-1] + 0.6)
    ax.set_ylim(0, 1.12 * top)
    ax.set_ylabel("speed error [%]\n(mean |v_meas - v_sim| / mean v_meas)")
    ax.set_title("Per run: each model's error (bars) against the noise floor (black lines)", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path, c.headline())


# ----------------------------------------------------------------------------------------- speed
def rms_after_startup(r: Run, values: np.ndarray) -> float:
    """rms of ``values`` over the samples after the start-up (all samples if none)."""
    after = r.t >= STARTUP_S
    return float(np.sqrt(np.mean(values[after] ** 2))) if after.any() else float(np.sqrt(np.mean(values**2)))


def _beat_mean(r: Run, values: np.ndarray) -> np.ndarray:
    """Moving mean over one tail beat: what is left of the residual once the beat's ripple and noise average out."""
    dt = float(np.median(np.diff(r.t)))
    n = max(1, round(1.0 / (r.frequency_hz * dt)))
    kernel = np.ones(n) / n
    return np.convolve(values, kernel, mode="same") / np.convolve(np.ones_like(values), kernel, mode="same")


def _residual_panel(ax: Any, c: Comparison, runs: Sequence[Run]) -> None:
    rb = runs[0]
    band = 2 * rb.noise * MM
    ax.fill_between(rb.t, -band, band, color=NOISE, lw=0, label="±2 std of the measurement noise")
    for j, (m, r) in enumerate(zip((c.before, c.best), runs)):
        ax.plot(r.t, r.residual * MM, color=_color(j), lw=0.5, alpha=0.35)
        rms = rms_after_startup(r, r.residual) * MM
        ax.plot(r.t, _beat_mean(r, r.residual) * MM, color=_color(j), lw=1.8, label=f"{m.label}: rms {rms:.1f} mm/s")
    ax.axhline(0, color="0.4", lw=0.8)
    after = rb.t >= STARTUP_S
    if after.sum() > 10:  # scale to the tested part: the estimator's end rows are noisier
        peak = max(float(np.percentile(np.abs(r.residual[after]), 99.5)) for r in runs)
        lim = 1.15 * max(peak, 2.5 * float(np.percentile(rb.noise[after], 95))) * MM
        ax.set_ylim(-lim, lim)
    ax.set_xlabel("t since the CPG started [s]")
    ax.set_ylabel("v_meas - v_sim [mm/s]")
    noise = rms_after_startup(rb, rb.noise) * MM
    ax.set_title(f"Residual (thin: raw; bold: mean over one beat; noise rms {noise:.1f} mm/s)", fontsize=10)
    ax.legend(fontsize=7.5, loc="upper right")


def plot_speed(c: Comparison, path: Path) -> Path:
    """The worst run: measured and simulated speed, the residual over time, the last beats enlarged."""
    name = c.worst_run
    rb, ra = c.before.runs[name], c.best.runs[name]
    fig = _figure(12, 7.5)
    grid = fig.add_gridspec(2, 3)
    full, zoom = fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 2])
    _residual_panel(fig.add_subplot(grid[1, :2]), c, (rb, ra))
    full.plot(rb.t, rb.v_meas, color=MEASURED, lw=0.6, label="measured")
    near = rb.t >= max(rb.t[0], rb.t[-1] - ZOOM_BEATS / rb.frequency_hz)
    zoom.plot(rb.t[near], rb.v_meas[near], "o", color=MEASURED, ms=2.2, label="measured")
    for j, (m, r) in enumerate(zip((c.before, c.best), (rb, ra))):
        full.plot(r.t, r.v_sim, color=_color(j), lw=1.1, label=f"{m.label}: error {r.error_percent:.1f}%")
        zoom.plot(r.t[near], r.v_sim[near], color=_color(j), lw=1.5)
    full.set_ylabel("resultant speed [m/s]")
    full.set_xlabel("t since the CPG started [s]")
    full.legend(fontsize=8, loc="lower right")
    full.set_title("Measured speed against the simulated speed of each model", fontsize=10)
    zoom.set_xlabel("t [s]")
    zoom.set_ylabel("resultant speed [m/s]")
    zoom.set_title(f"The last {ZOOM_BEATS} tail beats", fontsize=10)
    title = (
        f"Worst run under the {c.before.label}, {name} ({rb.frequency_hz:g} Hz, {rb.role}): error "
        f"{rb.error_percent:.1f}% → {ra.error_percent:.1f}% with {c.change} (noise floor {rb.floor_percent:.1f}%)"
    )
    return _save(fig, path, title)


# ----------------------------------------------------------------------------------------- phase
def _phase_panel(ax: Any, pair: tuple[PhaseAverage, PhaseAverage], labels: Sequence[str]) -> str:
    """Draw both curves of one run; the end of the panel's title."""
    if pair[0].mean is None:
        return " (skipped: too few beats)"
    if pair[0].noise:
        ax.axhspan(-pair[0].noise * MM, pair[0].noise * MM, color=NOISE, lw=0, label="noise level")
    for j, (p, label) in enumerate(zip(pair, labels)):
        if p.mean is not None:
            ax.plot(p.phase, p.mean * MM, "o-", color=_color(j), ms=3, lw=1.4, label=label)
    ax.axhline(0, color="0.4", lw=0.8)
    if pair[0].ratio is None or pair[1].ratio is None:
        return ""
    return f": {pair[0].ratio:.1f} → {pair[1].ratio:.1f} × noise"


def plot_phase(c: Comparison, path: Path) -> Path:
    """Each run's residual over the tail-beat phase, before and under the best fit after."""
    pairs = c.phases
    rows, cols = _grid(len(pairs))
    fig = _figure(4.2 * cols, 2.6 * rows + 0.6)
    labels = (c.before.label, c.best.label)
    for k, (name, pair) in enumerate(pairs.items()):
        ax = fig.add_subplot(rows, cols, k + 1)
        r = c.before.runs[name]
        ax.set_title(f"{name} ({r.frequency_hz:g} Hz){_phase_panel(ax, pair, labels)}", fontsize=9)
        ax.set_xlabel("tail-beat phase [cycles]", fontsize=8)
        ax.set_ylabel("residual [mm/s]", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
    title = (
        f"Residual over the tail-beat phase, before and with {c.change}: what the effect explains should vanish\n"
        f"({PHASE_BINS} bins after {STARTUP_S:g} s, each beat's mean removed; grey: the noise level, "
        "the rms of a curve of noise alone; title: curve rms in units of it)"
    )
    return _save(fig, path, title)


# ----------------------------------------------------------------------------------------- parameters
def _bounds(c: Comparison, name: str) -> tuple[float, float] | None:
    for m in c.models:
        if name in getattr(m.fit, "bounds", {}):
            lo, hi = m.fit.bounds[name]
            return float(lo), float(hi)
    info = c.param_info.get(name)
    return None if info is None else (info.lower, info.upper)


def _scale(ax: Any, bounds: tuple[float, float] | None, shown: list[float]) -> None:
    """Log axis between the bounds when they span decades; else linear around the values shown."""
    if bounds is not None and bounds[0] > 0 and math.isfinite(bounds[1]) and bounds[1] / bounds[0] >= 100:
        ax.set_yscale("log")
        for b in bounds:
            ax.axhline(b, color="0.6", ls="--", lw=0.8)
        return
    lo, hi = min(shown), max(shown)
    pad = 0.15 * (hi - lo) if hi > lo else 0.1 * max(abs(hi), 1e-6)
    ax.set_ylim(lo - pad, hi + pad)
    for b in bounds or ():
        if lo - pad < b < hi + pad:
            ax.axhline(b, color="0.6", ls="--", lw=0.8)


def _parameter_panel(ax: Any, c: Comparison, name: str) -> None:
    shown = []
    info = c.param_info.get(name)
    for j, m in enumerate(c.models):
        got = interval(m, name)
        if got is None:  # not in this model: it sits at its default (an effect: off)
            v = 0.0 if info is None else info.default
            ax.plot(j, v, "x", color=_color(j), ms=7, mew=2)
            ax.annotate("not fitted", (j, v), textcoords="offset points", xytext=(6, 3), fontsize=7, color=_color(j))
            shown.append(v)
            continue
        v, lo, hi = got
        face = "w" if name in m.fit.uncertainty_.at_bound else _color(j)
        ax.errorbar(j, v, yerr=[[v - lo], [hi - v]], fmt="o", color=_color(j), ms=6, capsize=5, lw=1.6, mfc=face)
        shown += [v, lo, hi]
    _scale(ax, _bounds(c, name), shown)
    ax.set_xlim(-0.6, len(c.models) - 0.4)
    ax.set_xticks(range(len(c.models)), [m.label for m in c.models], fontsize=7, rotation=12)
    ax.tick_params(axis="y", labelsize=7)
    unit = f" [{info.unit}]" if info is not None and info.unit else ""
    what = f"{info.description}\n" if info is not None and info.description else ""
    ax.set_title(f"{what}{name}{unit}: {_change(c, name)}", fontsize=8.5, **_emphasis(c, name))


def _change(c: Comparison, name: str) -> str:
    """'before -> best after' where both fit it; else the value under each model that fits it."""
    first, last = interval(c.before, name), interval(c.best, name)
    if first and last:
        return f"{first[0]:.3g} → {last[0]:.3g}"
    got = [(m.label, interval(m, name)) for m in c.models]
    return ", ".join(f"{v[0]:.3g} ({label})" for label, v in got if v is not None)


def _emphasis(c: Comparison, name: str) -> dict[str, str]:
    """Red for a parameter that moved beyond the other model's interval; bold also for one the ranking names."""
    hot = moved(c, name)
    bold = hot or name in c.absorbed_by
    return {"color": "C3" if hot else "k", "fontweight": "bold" if bold else "normal"}


def plot_parameters(c: Comparison, path: Path) -> Path:
    """One panel per parameter: its value under each model with the 95% interval, the bounds dashed."""
    names = parameter_names(c)
    rows, cols = _grid(len(names), 5)
    fig = _figure(3.0 * cols, 2.9 * rows + 0.7)
    for k, name in enumerate(names):
        _parameter_panel(fig.add_subplot(rows, cols, k + 1), c, name)
    absorbed = f"; bold: absorbs the effect per the ranking ({', '.join(c.absorbed_by)})" if c.absorbed_by else ""
    title = (
        f"How the parameters move with {c.change}: values with 95% intervals\n"
        f"(hollow: on a bound; dashed: the bounds; red: a value outside the other model's interval{absorbed})"
    )
    return _save(fig, path, title)


PLOTS = {"errors": plot_errors, "speed": plot_speed, "phase": plot_phase, "parameters": plot_parameters}

__all__ = ["COLORS", "PLOTS", "plot_errors", "plot_parameters", "plot_phase", "plot_speed", "rms_after_startup"]
