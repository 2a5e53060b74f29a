"""A figure like the paper's Fig. 10 (b): reel angles and servo power over two steady cycles.

The paper plots each servo's angle A_i and power P_W,i at 1 Hz; here the power is
the model's mechanical power at the reel (tau_Di dA_i/dt), so a servo that is back-
driven shows negative power, which a real servo's electrical power never does.
A bare matplotlib Figure with its own Agg canvas (no pyplot state), written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from werofi_cg.model.servo import ServoMeasures
from werofi_cg.outputs import atomic_path

#: Tail-beat cycles shown, ending at the last sample (the steady cycle and the one before).
CYCLES = 2


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def servo_figure(measures: ServoMeasures, path: Path, title: str | None = None) -> Path:
    """Write the reel angles (top) and both servos' power (bottom) over the last two CPG cycles to ``path``.

    The cycles are those of ``measures.cycle`` (the CPG's own period, not 1/nu); the
    legend gives each servo's mean and peak-to-peak power over the last one.
    """
    t_a, t_b = measures.cycle
    start = t_b - CYCLES * (t_b - t_a)
    keep = measures.t >= start - 1e-12
    t = measures.t[keep] - start
    fig = _figure(7.5, 6.0)
    angles, power = fig.subplots(2, 1, sharex=True)
    for i, color in enumerate(("C0", "C3")):
        angles.plot(t, measures.A[keep, i], color=color, label=f"A{i + 1}")
        label = (
            f"P{i + 1}: mean {measures.mean_power[i]:.3g} W, PTP {measures.ptp_power[i]:.3g} W, "
            f"mean |tau| {measures.mean_abs_tau[i]:.3g} N m"
        )
        power.plot(t, measures.P[keep, i], color=color, label=label)
    power.plot(t, measures.P[keep].sum(axis=1), "k--", lw=1, label=f"P1 + P2: mean {measures.total_power:.3g} W")
    for ax in (angles, power):
        ax.axvline(t_a - start, color="0.6", lw=0.8)
        ax.axhline(0.0, color="0.8", lw=0.6)
        ax.tick_params(labelsize=8)
    angles.legend(fontsize=7, loc="upper right")
    power.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=1, frameon=False)
    angles.set_ylabel("reel angle A [rad]", fontsize=9)
    power.set_ylabel("mechanical power [W]", fontsize=9)
    power.set_xlabel(f"t [s] from {start:.2f} s (the last cycle right of the grey line)", fontsize=9)
    suffix = f"U = {measures.U:.4g} m/s, COT = {measures.cot:.3g} J/m"
    fig.suptitle(f"{title}: {suffix}" if title else suffix, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return Path(path)
