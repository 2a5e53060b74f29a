"""The comparison's figures: like the paper's Fig. 10 (servo angle and power) and Fig. 12 (U and COT).

servo_power.png (Fig. 10): one column per design at the lowest frequency of the sweep (the
paper's is 1 Hz): the first and last servos' angles over two steady CPG cycles on top, their
power below, mechanical solid and electrical (the servo-loss model) dashed, with the means
and peak-to-peak values in the legend. speed_cot.png (Fig. 12): U in body lengths per second
and COT (mechanical solid, electrical dashed) against f, one colour per design. Bare
matplotlib Figures on their own Agg canvas (no pyplot state), written atomically.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.compare.gaits import GaitResult
from werofi_cg.compare.table import Design
from werofi_cg.outputs import write_atomic

COLORS = ("C0", "C3", "C2", "C1", "C4", "C5")


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path, title: str) -> Path:
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    return write_atomic(path, buf.getvalue())


def servo_power_figure(designs: Sequence[Design], results: Sequence[GaitResult], path: Path) -> Path:
    """Fig. 10: per design (columns) the first and last servos' angle (top) and power (bottom)."""
    fig = _figure(5.2 * len(designs), 6.4)
    axes = np.asarray(fig.subplots(2, len(designs), sharex="col", squeeze=False))
    for col, r in enumerate(results):
        d = designs[r.job.design]
        t = np.asarray(r.trace_t)
        ends = sorted({0, len(d.servos) - 1})
        for n, i in enumerate(ends):
            color = COLORS[n]
            axes[0, col].plot(t, np.degrees(r.trace_angle[i]), color=color, label=f"A{i + 1} ({d.servos[i]})")
            axes[1, col].plot(
                t,
                r.trace_power[i],
                color=color,
                label=f"P{i + 1} mechanical: mean {r.mean_power[i]:.3g} W, PTP {r.ptp_power[i]:.3g} W",
            )
            axes[1, col].plot(
                t,
                r.trace_el[i],
                color=color,
                ls="--",
                label=f"P{i + 1} electrical: mean {r.el_mean[i]:.3g} W, PTP {r.el_ptp[i]:.3g} W",
            )
        axes[0, col].set_title(
            f"{d.name}, {r.job.frequency:g} Hz, a = {100 * d.tip:.3g} cm: U = {r.U:.3g} m/s", fontsize=9
        )
        axes[0, col].set_ylabel("servo angle [deg]", fontsize=9)
        axes[1, col].set_ylabel("servo power [W]", fontsize=9)
        axes[1, col].set_xlabel("t [s] over the last two steady CPG cycles", fontsize=9)
        for ax in axes[:, col]:
            ax.axhline(0.0, color="0.8", lw=0.6)
            ax.tick_params(labelsize=8)
            ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path, "Servo angle and power (like the paper's Fig. 10): mechanical solid, electrical dashed")


def speed_cot_figure(designs: Sequence[Design], results: Sequence[GaitResult], path: Path) -> Path:
    """Fig. 12: U [BL/s] and COT [J/m] (mechanical, electrical) against f, one colour per design."""
    fig = _figure(10.0, 4.2)
    speed, cot = fig.subplots(1, 2)
    for k, d in enumerate(designs):
        rows = sorted((r for r in results if r.job.design == k), key=lambda r: r.job.frequency)
        f = [r.job.frequency for r in rows]
        color = COLORS[k % len(COLORS)]
        settled = np.array([r.settled for r in rows])
        u = np.array([r.U / d.body_length for r in rows])
        speed.plot(f, u, "-", color=color, label=d.name)
        speed.plot(np.array(f)[settled], u[settled], "o", color=color)
        speed.plot(np.array(f)[~settled], u[~settled], "o", mfc="none", color=color)
        cot.plot(f, [r.cot for r in rows], "o-", color=color, label=f"{d.name}, mechanical")
        cot.plot(f, [r.cot_el for r in rows], "s--", color=color, label=f"{d.name}, electrical")
        over = [(r.job.frequency, r.cot_el) for r in rows if r.exceeded]
        if over:
            cot.plot(*zip(*over), "x", color="k", ms=9, label=f"{d.name}: a servo limit exceeded")
    speed.set_xlabel("f [Hz]")
    speed.set_ylabel("U [BL/s]")
    speed.set_title("(a) speed (open markers: not settled)", fontsize=9)
    cot.set_xlabel("f [Hz]")
    cot.set_ylabel("COT = P / U [J/m]")
    cot.set_yscale("log" if _spread([r.cot for r in results] + [r.cot_el for r in results]) else "linear")
    cot.set_title("(b) cost of transport", fontsize=9)
    for ax in (speed, cot):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return _save(fig, path, "Speed and cost of transport against frequency (like the paper's Fig. 12)")


def _spread(values: Sequence[float]) -> bool:
    """Whether positive values span more than a decade (a log axis then shows both kinds of COT)."""
    v = [x for x in values if x > 0 and math.isfinite(x)]
    return bool(v) and len(v) == len(values) and max(v) / min(v) > 10


__all__ = ["servo_power_figure", "speed_cot_figure"]
