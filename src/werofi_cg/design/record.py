"""A Design as the record design.json holds (plain JSON types, no CasADi)."""

from __future__ import annotations

import math
from typing import Any

from werofi_cg.design.criterion import DETECT, Prediction
from werofi_cg.design.plan import Design

METHOD = (
    "Greedy T-optimal design: each run added is the gait (grid over MODEL.md Sec. 9's operating range, "
    "within the servo limits) that most raises every candidate's noncentrality, capped at the value where "
    "the refit confirms it with probability 0.9; the noncentrality is the refit's Laplace likelihood ratio "
    "of the candidate's signature at its typical value, less what a re-tuning of the baseline on the "
    "measured and the chosen runs together can mimic, linearised at the baseline fitted with the candidate "
    "at its typical value."
)


COEFFICIENT_METHOD = (
    "Greedy D_s-optimal design: each run added is the gait (grid over MODEL.md Sec. 9's operating range, "
    "within the servo limits) that most reduces the sum of the log predicted 95% half-widths of the "
    "coefficients asked for, every free baseline parameter a nuisance: the least-absolute-deviation "
    "sandwich over the measured and the chosen runs, linearised at the baseline fit."
)


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _prediction(p: Prediction) -> dict[str, Any]:
    if not math.isfinite(p.detection_probability):  # a coefficient: only its interval is predicted
        return {"half_width": {k: _num(v) for k, v in p.half_width.items()}}
    return {
        "detection_probability": _num(p.detection_probability),
        "distinguishable": bool(p.detection_probability >= DETECT),
        "noncentrality": _num(p.noncentrality),
        "half_width": {k: _num(v) for k, v in p.half_width.items()},
    }


def spec_string(name: str, run: dict[str, Any]) -> str:
    """The run as a ``python -m werofi_cg.synth --experiment`` value."""
    return (
        f"name={name},f={run['frequency_hz']:g},a={run['amplitude_m']:g},b={run['bias_rad']:g},"
        f"heading={run['heading0_rad']:.6g},duration={run['duration_s']:g}"
    )


def to_json(d: Design, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """design.json: ``runs`` in the order to do them, each with DATA.md keys and per-candidate predictions."""
    runs = []
    for k, s in enumerate(d.runs, start=1):
        run = {
            "frequency_hz": s.gait.frequency_hz,
            "amplitude_m": s.gait.amplitude_m,
            "bias_rad": s.gait.bias_rad,
            "heading0_rad": s.gait.heading0_rad,
            "duration_s": s.duration_s,
            "peak_torque_nm": _num(s.peak_torque_nm),
            "peak_mechanical_power_w": _num(s.peak_power_w),
            "predictions": {e: _prediction(p) for e, p in s.predictions.items()},
        }
        run["experiment"] = spec_string(f"design{k}", run)
        runs.append(run)
    return {
        "method": METHOD if d.kind == "effects" else COEFFICIENT_METHOD,
        "kind": d.kind,  # "effects": tell candidates apart; "coefficients": narrow baseline parameters
        "candidates": {c.effect: dict(zip(c.parameters, c.typical)) for c in d.candidates},
        "runs": runs,
        "now": {e: _prediction(p) for e, p in d.now.items()},
        "diagnosis_detection_probability": {e: _num(v) for e, v in d.diagnosis_detection.items()},
        "servo_limits": {
            "peak_torque_nm": d.limits.torque_nm,
            "peak_power_w": d.limits.power_w,
            "note": "per servo; the model's power is mechanical, a lower bound of the electrical power the "
            "limit is about (MODEL.md Sec. 9: assumed defaults)",
        },
        "gaits_probed": d.gaits_probed,
        "gaits_refused_by_servo_limits": d.gaits_refused,
        "noise": d.noise,
        "baseline": d.baseline,
        "alternatives": d.alternatives,
        "warnings": list(d.warnings),
        **(extra or {}),
    }
