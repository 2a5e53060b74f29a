"""The paper's three claims of Sec. V, judged in the model: holds / does not hold, with the numbers.

The first design plays WE-Rofi's part, each other one RobotShark's. Each claim is judged
twice: on the model's mechanical power (the inverse dynamics, what the servo's output
delivers) and on the electrical power of the servo-loss model at the stated parameters,
because the paper measured electrical power and the two differ in kind, not only in size.

1. Load balance (Fig. 10, at the lowest frequency): the first servo's mean power over the
   last one's is nearer 1 for the first design, |ln r| smaller, both means positive (a servo
   that is back-driven on average takes work from the water or the other servo, and a ratio
   of powers does not measure balance then: said so); and the same on mean |tau|.
2. Power smoothness (Fig. 10): each of the first design's first and last servos has a smaller
   peak-to-peak power than the other design's.
3. Frequency and efficiency (Fig. 12): the first design's COT falls at every step of f, the
   other's does not; and the other exceeds a servo limit within the sweep while the first
   stays inside them. The speeds the paper quotes are set beside the model's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from werofi_cg.compare.gaits import GaitResult
from werofi_cg.compare.table import Design

#: The paper's numbers (Sec. V): mean and peak-to-peak power of the first and last servos at 1 Hz [W].
PAPER = {
    "serial": {"mean": (8.88, 2.99), "ptp": (8.07, 3.62), "speed": "0.66 BL/s at 2 Hz"},
    "wire": {"mean": (2.72, 2.36), "ptp": (3.43, 2.46), "speed": "0.91 BL/s at 4 Hz"},
}


def _word(holds: bool) -> str:
    return "holds" if holds else "does not hold"


def _ratio_text(first: float, last: float) -> str:
    return f"{first:.3g}/{last:.3g} W" + (f" (ratio {first / last:.3g})" if last != 0 else "")


def _balance(a: tuple[float, float], b: tuple[float, float], names: tuple[str, str], unit: str) -> tuple[bool, str]:
    """Whether design a's first/last values are nearer each other than b's (both positive), and why not."""
    for vals, name in ((a, names[0]), (b, names[1])):
        if min(vals) <= 0:
            which = "first" if vals[0] <= 0 else "last"
            return False, (
                f"{name}'s {which} servo is back-driven on average (mean {min(vals):.3g} {unit}): it takes work "
                "from the water or, through the structure, from the other servo, so a ratio of the two does not "
                "measure balance"
            )
    ra, rb = a[0] / a[1], b[0] / b[1]
    holds = abs(math.log(ra)) < abs(math.log(rb))
    return holds, f"first/last {ra:.3g} for {names[0]} against {rb:.3g} for {names[1]}"


def claim_balance(designs: Sequence[Design], a: GaitResult, b: GaitResult, explain: GaitResult | None) -> list[str]:
    """Claim 1 at one frequency: the first design balances its servos' loads, the other does not."""
    na, nb = designs[a.job.design].name, designs[b.job.design].name
    lines = [
        f"Claim 1, load balance at {a.job.frequency:g} Hz (paper: RobotShark {_ratio_text(*PAPER['serial']['mean'])}, "
        f"WE-Rofi {_ratio_text(*PAPER['wire']['mean'])}, electrical)."
    ]
    for what, va, vb, unit in (
        ("mechanical mean power", a.mean_power, b.mean_power, "W"),
        ("electrical mean power", a.el_mean, b.el_mean, "W"),
        ("mean |tau|", a.mean_abs_tau, b.mean_abs_tau, "N m"),
    ):
        holds, why = _balance((va[0], va[-1]), (vb[0], vb[-1]), (na, nb), unit)
        lines.append(
            f"- {what}: {_word(holds)} in the model. {na} {va[0]:.3g}/{va[-1]:.3g} {unit}, "
            f"{nb} {vb[0]:.3g}/{vb[-1]:.3g} {unit}: {why}."
        )
    if explain is not None:
        e = explain
        r0, r = e.mean_abs_tau[0] / e.mean_abs_tau[-1], a.mean_abs_tau[0] / a.mean_abs_tau[-1]
        nearer = "nearer 1" if abs(math.log(r0)) < abs(math.log(r)) else "no nearer 1"
        lines.append(
            f"- why: {na}'s elastic spine (its stiffness an assumption, docs/model.md; the paper gives none) couples "
            f"the servos: with the servo angles out of phase, one pushes power through it into the other. With the "
            f"spine's stiffness at 0 the mechanical means are {e.mean_power[0]:.3g}/{e.mean_power[-1]:.3g} W and "
            f"the mean |tau| {e.mean_abs_tau[0]:.3g}/{e.mean_abs_tau[-1]:.3g} N m, first/last {r0:.3g}: {nearer} "
            f"than with it ({r:.3g})."
        )
    return lines


def claim_smoothness(designs: Sequence[Design], a: GaitResult, b: GaitResult, explain: GaitResult | None) -> list[str]:
    """Claim 2 at one frequency: the first design's servo power oscillates less (peak-to-peak)."""
    na, nb = designs[a.job.design].name, designs[b.job.design].name
    p_serial, p_wire = PAPER["serial"]["ptp"], PAPER["wire"]["ptp"]
    lines = [
        f"Claim 2, power smoothness (peak-to-peak) at {a.job.frequency:g} Hz (paper: RobotShark "
        f"{p_serial[0]:g}/{p_serial[1]:g} W, WE-Rofi {p_wire[0]:g}/{p_wire[1]:g} W for the first/last servo)."
    ]
    for what, va, vb in (("mechanical", a.ptp_power, b.ptp_power), ("electrical", a.el_ptp, b.el_ptp)):
        holds = va[0] < vb[0] and va[-1] < vb[-1]
        lines.append(
            f"- {what}: {_word(holds)} in the model. {na} {va[0]:.3g}/{va[-1]:.3g} W, {nb} {vb[0]:.3g}/{vb[-1]:.3g} W."
        )
    if explain is not None:
        e = explain
        adds = e.ptp_power[0] < a.ptp_power[0] and e.ptp_power[-1] < a.ptp_power[-1]
        effect = "adds to the oscillation of their power" if adds else "smooths their power"
        lines.append(
            f"- why: with {na}'s spine stiffness at 0 (every EI, docs/model.md: an assumption, the paper gives "
            f"none) its mechanical PTP is {e.ptp_power[0]:.3g}/{e.ptp_power[-1]:.3g} W: the elastic spine's energy "
            f"goes back and forth through the servos every half cycle, which in the model {effect}."
        )
    return lines


def _falls(values: Sequence[float]) -> bool:
    return all(b < a for a, b in zip(values, values[1:]))


def claim_frequency(designs: Sequence[Design], a_rows: list[GaitResult], b_rows: list[GaitResult]) -> list[str]:
    """Claim 3 over the sweep: the first design's COT falls with f, the other's does not; limits; speeds."""
    da, db = designs[a_rows[0].job.design], designs[b_rows[0].job.design]
    fs = [r.job.frequency for r in a_rows]
    lines = [
        f"Claim 3, frequency and COT over {fs[0]:g}-{fs[-1]:g} Hz (paper: RobotShark {PAPER['serial']['speed']}, "
        f"stopped there by its first servo's power; WE-Rofi {PAPER['wire']['speed']} with a COT that falls with f)."
    ]
    for what, attr in (("mechanical COT", "cot"), ("electrical COT", "cot_el")):
        ca, cb = [getattr(r, attr) for r in a_rows], [getattr(r, attr) for r in b_rows]
        holds = _falls(ca) and not _falls(cb)
        lines.append(
            f"- {what}: {_word(holds)} in the model. {da.name} {' -> '.join(f'{v:.3g}' for v in ca)} J/m "
            f"({'falls' if _falls(ca) else 'does not fall'} with f), {db.name} "
            f"{' -> '.join(f'{v:.3g}' for v in cb)} J/m ({'falls' if _falls(cb) else 'does not fall'})."
        )
    over_a = [(r.job.frequency, r.exceeded) for r in a_rows if r.exceeded]
    over_b = [(r.job.frequency, r.exceeded) for r in b_rows if r.exceeded]
    holds = bool(over_b) and not over_a
    detail = (
        "; ".join(
            f"{name} at {f:g} Hz: {', '.join(ex)}"
            for name, rows in ((da.name, over_a), (db.name, over_b))
            for f, ex in rows
        )
        or "no servo limit is exceeded by either design"
    )
    lines.append(f"- servo limits: {_word(holds)} in the model ({detail}).")
    best_a = max(a_rows, key=lambda r: r.U)
    best_b = max(b_rows, key=lambda r: r.U)
    lines.append(
        f"- speed: {da.name} reaches {best_a.U / da.body_length:.3g} BL/s ({best_a.U:.3g} m/s) at "
        f"{best_a.job.frequency:g} Hz, {db.name} {best_b.U / db.body_length:.3g} BL/s ({best_b.U:.3g} m/s) at "
        f"{best_b.job.frequency:g} Hz; at each frequency {db.name} swims at "
        f"{', '.join(f'{b.U / a.U:.2g}' for a, b in zip(a_rows, b_rows))} of {da.name}'s speed."
    )
    if len(a_rows) >= 2:
        f0, f1 = a_rows[0].job.frequency, a_rows[-1].job.frequency
        lines.append(
            f"- why: with quadratic drag U grows about as f and the power the water takes as U^3, so the "
            f"mechanical COT grows about as f^2 ({(f1 / f0) ** 2:.3g}x from {f0:g} to {f1:g} Hz; the model: "
            f"{a_rows[-1].cot / a_rows[0].cot:.3g}x for {da.name}, {b_rows[-1].cot / b_rows[0].cot:.3g}x for "
            f"{db.name}). The electrical COT carries each servo's no-load power P0, paid whatever the speed, "
            "which a faster swim spreads over more metres: that part falls with f for every design."
        )
    return lines


def verdicts(
    designs: Sequence[Design],
    results: Sequence[GaitResult],
    loss: dict[str, float],
    explain: dict[int, GaitResult],
) -> str:
    """verdicts.md: per pair (first design, each other), the three claims; ``explain`` by design: spine off."""
    by = {
        d: sorted((r for r in results if r.job.design == d), key=lambda r: r.job.frequency) for d in range(len(designs))
    }
    loss_text = ", ".join(f"{k} = {v:g}" for k, v in loss.items())
    out = [
        "# The paper's comparison (Sec. V) in the model",
        "",
        f"The model's power is mechanical: the torque at each servo's output times its speed, from the inverse "
        f"dynamics. The paper measured electrical power, which is not the same thing: a servo draws power at rest "
        f"and while it holds a load, loses more in its windings the harder it pushes, and burns, rather than "
        f"returns, the work it is given back. Each claim is judged on both, the electrical power from the "
        f"servo-loss model at {loss_text} (P0 [W] no-load, c_cu [W/(N m)^2] copper, eta efficiency while driving, "
        "regen the share of back-driven power returned), the same for every servo of every design.",
        "",
    ]
    first = designs[0]
    for j in range(1, len(designs)):
        a, b = by[0], by[j]
        out += [f"## {first.name} against {designs[j].name}", ""]
        out += claim_balance(designs, a[0], b[0], explain.get(0)) + [""]
        out += claim_smoothness(designs, a[0], b[0], explain.get(0)) + [""]
        out += claim_frequency(designs, a, b) + [""]
    return "\n".join(out)


__all__ = ["PAPER", "verdicts"]
