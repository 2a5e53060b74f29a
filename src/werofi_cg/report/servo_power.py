"""Measured against simulated servo power (identify/servo_loss.py): figures, tables and words for fit and diagnosis."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: The time shown of each run's power: the last two CPG cycles, where the swim is steadiest.
CYCLES_SHOWN = 2


def power_axes(ax: Any, track: Any, loss: Any, servo: int) -> None:
    """Servo ``servo`` (0 or 1) of one run: measured, mechanical and (with a loss fit) electrical power."""
    t = track.setup.t
    if track.cycle is not None:
        t_a, t_b = track.cycle
        shown = t >= t_b - CYCLES_SHOWN * (t_b - t_a)
    else:
        shown = np.ones(t.size, dtype=bool)
    ax.plot(t[shown], track.measured[shown, servo], color="0.55", lw=1, label="measured")
    ax.plot(t[shown], track.mechanical[shown, servo], color="C0", lw=1.1, label="mechanical (model)")
    if loss is not None:
        electrical = loss.electrical(track.tau[shown], track.mechanical[shown])
        ax.plot(t[shown], electrical[:, servo], color="C3", lw=1.1, ls="--", label="electrical (loss model)")
    ax.axhline(0.0, color="0.8", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"P{servo + 1} [W]")
    ax.set_title(f"servo {servo + 1} power, last {CYCLES_SHOWN} CPG cycles")
    ax.legend(loc="upper right", fontsize=7)


def plot_power_summary(path: Path, power: Any) -> None:
    """Mean and peak-to-peak power per run and servo over the last CPG cycle: measured, mechanical, electrical."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [e for e in power.record["experiments"] if e["cycle_s"] is not None]
    kinds = [k for k in ("measured", "mechanical", "electrical") if rows and k in rows[0]]
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    x = np.arange(len(rows))
    width = 0.8 / max(len(kinds), 1)
    for col, servo in enumerate((0, 1)):
        for row, (key, label) in enumerate((("mean_W", "mean power [W]"), ("ptp_W", "peak-to-peak power [W]"))):
            ax = axes[row, col]
            for k, kind in enumerate(kinds):
                values = [e[kind][key][servo] for e in rows]
                ax.bar(x + (k - (len(kinds) - 1) / 2) * width, values, width, label=kind, color=f"C{[7, 0, 3][k]}")
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.set_ylabel(label)
            ax.set_title(f"servo {servo + 1}")
            ax.set_xticks(x, [e["name"] for e in rows], rotation=45, ha="right", fontsize=8)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Servo power over each run's last CPG cycle: measured against the model")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _pair(values: list | None) -> str:
    return "-" if values is None else " / ".join(f"{v:.3f}" for v in values)


def power_summary(record: dict) -> list[str]:
    """Lines on servo power (fit.json's ``servo_loss``): the loss model and each run's measured vs model power."""
    lines = []
    if record.get("parameters"):
        lines += [f"servo loss model, fitted on {', '.join(record['fitted_on'])}: {record['model']}", ""]
        lines.append(f"{'parameter':10s} {'value':>10s}   95% interval")
        for name, value in record["parameters"].items():
            if value is None:
                lines.append(f"{name:10s} {'-':>10s}   (not identifiable from these runs)")
                continue
            lo, hi = (("-" if v is None else f"{v:.4f}") for v in record["ci95"][name])
            lines.append(f"{name:10s} {value:10.4f}   [{lo}, {hi}]")
        lines.append("")
    if "not_fitted" in record:
        lines += [f"servo loss model not fitted: {record['not_fitted']}", ""]
    lines.append("servo power over the last CPG cycle, servo 1 / servo 2 [W]: mean, peak-to-peak; RMS error")
    for e in record["experiments"]:
        kinds = [k for k in ("measured", "mechanical", "electrical") if k in e]
        parts = [f"{k} {_pair(e[k]['mean_W'])}, {_pair(e[k]['ptp_W'])}" for k in kinds]
        errors = "; ".join(f"{k} {_pair(v['rms_W'])}" for k, v in e["error"].items())
        lines.append(f"  {e['name']} ({e['role']}): " + "; ".join(parts) + f"; RMS error: {errors}")
    return lines


def power_table(record: dict) -> list[list[str]]:
    """The diagnosis page's table: per run, mean and peak-to-peak power of both servos, and the RMS errors."""
    kinds = [
        k for k in ("measured", "mechanical", "electrical") if record["experiments"] and k in record["experiments"][0]
    ]
    head = ["run", "role", *(f"{k} mean / ptp [W]" for k in kinds), *(f"RMS error, {k} [W]" for k in kinds[1:])]
    rows = [head]
    for e in record["experiments"]:
        cells = [f"{_pair(e[k]['mean_W'])}; {_pair(e[k]['ptp_W'])}" for k in kinds]
        rows.append([e["name"], e["role"], *cells, *(_pair(e["error"][k]["rms_W"]) for k in kinds[1:])])
    return rows


def power_sentences(record: dict) -> list[str]:
    """What the servo power comparison says, in words."""
    said = []
    runs = record["experiments"]
    mech = [np.mean(e["error"]["mechanical"]["rms_W"]) for e in runs]
    said.append(
        f"{len(runs)} run(s) have measured servo power. The model's mechanical power P = tau dA/dt differs "
        f"from it by {np.mean(mech):.3g} W RMS on average; a servo's electrical losses are not in it."
    )
    if record.get("parameters"):
        p, ci = record["parameters"], record["ci95"]

        def show(name: str) -> str:
            if p[name] is None:
                return f"{name} not identifiable"
            lo, hi = ("-" if v is None else f"{v:.3g}" for v in ci[name])
            return f"{name} = {p[name]:.3g} [{lo}, {hi}]"

        elec = [np.mean(e["error"]["electrical"]["rms_W"]) for e in runs]
        said.append(
            f"The servo loss model ({record['model']}), fitted on {', '.join(record['fitted_on'])}, gives "
            + ", ".join(show(n) for n in p)
            + f" (95% intervals). With it the error falls to {np.mean(elec):.3g} W RMS."
        )
    else:
        why = record.get("not_fitted", "no identify-role run has P columns")
        said.append(f"No loss model is fitted: {why}.")
    return said


__all__ = ["CYCLES_SHOWN", "plot_power_summary", "power_axes", "power_sentences", "power_summary", "power_table"]
