"""compare.csv and the table on stdout: one row per design and frequency.

Columns: the design (the fish's name), f, the tail-tip amplitude reached and what was scaled
to reach it, U in m/s and body lengths per second, Sw = U / (f L), whether the speed
settled; then per servo i (the fish's servos in chain order; a design with fewer servos
leaves the cells empty) its mechanical mean and peak-to-peak power, mean |tau|, and the
electrical mean and peak-to-peak power of the servo-loss model; the load balance (mean
power of the first servo over the last, mechanical and electrical), COT (mechanical and
electrical, the servos' total mean power over the mean speed, both over the same steady CPG
cycle), the power the water takes, and the servo limits exceeded (each servo's peak torque
and peak electrical power against its fish file's limits, speed and angle where given).
Floats are written with ``repr`` (they read back to the same bits).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from werofi_cg.compare.gaits import GaitResult


@dataclass(frozen=True)
class Design:
    """One fish of the comparison, as the table names it."""

    name: str
    servos: tuple[str, ...]  # the servos' names, in order
    body_length: float  # m
    scale: str  # what was scaled to match the amplitude
    scale_value: float
    tip: float  # the tail-tip amplitude reached [m]


SERVO_COLUMNS = ("P{i}_mean_W", "P{i}_ptp_W", "tau{i}_mean_abs_Nm", "Pel{i}_mean_W", "Pel{i}_ptp_W")


def balance(first: float, last: float) -> float:
    """Mean power of the first servo over the last (NaN when the last does no work on average)."""
    return first / last if last != 0 else math.nan


def columns(n_servos: int) -> list[str]:
    head = ["design", "f_Hz", "amplitude_m", "scale", "scale_value", "U_m_s", "U_BL_s", "Sw", "settled"]
    servo = [c.format(i=i + 1) for i in range(n_servos) for c in SERVO_COLUMNS]
    tail = ["balance_mech", "balance_el", "COT_J_m", "COT_el_J_m", "water_W", "limit_exceeded"]
    return head + servo + tail


def row(design: Design, r: GaitResult, n_servos: int) -> dict[str, object]:
    """The CSV row of one result (``n_servos`` columns of servos)."""
    f = r.job.frequency
    out: dict[str, object] = {
        "design": design.name,
        "f_Hz": f,
        "amplitude_m": design.tip,
        "scale": design.scale,
        "scale_value": design.scale_value,
        "U_m_s": r.U,
        "U_BL_s": r.U / design.body_length,
        "Sw": r.U / (f * design.body_length),
        "settled": r.settled,
    }
    for i in range(n_servos):
        values = (r.mean_power, r.ptp_power, r.mean_abs_tau, r.el_mean, r.el_ptp)
        for name, v in zip(SERVO_COLUMNS, values):
            out[name.format(i=i + 1)] = v[i] if i < len(v) else None
    out |= {
        "balance_mech": balance(r.mean_power[0], r.mean_power[-1]),
        "balance_el": balance(r.el_mean[0], r.el_mean[-1]),
        "COT_J_m": r.cot,
        "COT_el_J_m": r.cot_el,
        "water_W": r.water,
        "limit_exceeded": "; ".join(r.exceeded) or "none",
    }
    return out


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    text = str(value)
    return f'"{text}"' if any(c in text for c in ',"\n') else text


def csv_text(designs: Sequence[Design], results: Sequence[GaitResult]) -> str:
    """compare.csv: the header, then one row per result in design and frequency order."""
    n = max(len(d.servos) for d in designs)
    names = columns(n)
    lines = [",".join(names)]
    for r in sorted(results, key=lambda r: (r.job.design, r.job.frequency)):
        cells = row(designs[r.job.design], r, n)
        lines.append(",".join(_cell(cells[c]) for c in names))
    return "\n".join(lines) + "\n"


def text_table(designs: Sequence[Design], results: Sequence[GaitResult]) -> str:
    """The table for stdout: per design and f, speed, the first and last servo's power and torque, COT."""
    w = max(16, *(len(d.name) for d in designs))
    head = (
        f"{'design':<{w}} {'f':>4} {'U m/s':>7} {'BL/s':>5} {'Sw':>5}  "
        f"{'P1 mean/PTP W':>14} {'Plast mean/PTP W':>16} {'|tau| 1/last':>12}  "
        f"{'el P1 / Plast W':>15} {'el PTP 1/last W':>15}  {'COT mech/el J/m':>15}  limits"
    )
    lines = [head]
    for r in sorted(results, key=lambda r: (r.job.design, r.job.frequency)):
        d = designs[r.job.design]
        lines.append(
            f"{d.name:<{w}} {r.job.frequency:>4g} {r.U:>7.4f} {r.U / d.body_length:>5.3f} "
            f"{r.U / (r.job.frequency * d.body_length):>5.3f}  "
            f"{r.mean_power[0]:>6.3f}/{r.ptp_power[0]:<7.3f} {r.mean_power[-1]:>7.3f}/{r.ptp_power[-1]:<8.3f} "
            f"{r.mean_abs_tau[0]:>5.3f}/{r.mean_abs_tau[-1]:<6.3f}  "
            f"{r.el_mean[0]:>6.3f}/{r.el_mean[-1]:<8.3f} {r.el_ptp[0]:>6.3f}/{r.el_ptp[-1]:<8.3f}  "
            f"{r.cot:>6.3f}/{r.cot_el:<8.3f}  {'; '.join(r.exceeded) or 'none'}"
        )
    return "\n".join(lines) + "\n"


__all__ = ["Design", "balance", "columns", "csv_text", "row", "text_table"]
