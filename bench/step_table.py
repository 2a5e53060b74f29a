"""Measure the RK4 step each gait needs for 0.1 mm, and write the table ``model/steps.py`` reads.

``python -m bench.step_table [--out src/werofi_cg/model/step_table.json]``

For every gait of the grid below (the library model at its own parameters, from rest,
both signs of the bias), the marker track at steps of 0.1 s / k is compared at each of
its nodes with a run at 1/2400 s. A gait's entry is the smallest k from which on every
finer k of the ladder keeps the largest error within the tolerance. About five minutes
on one core. Also checks the step-doubling estimate of ``measure_step`` on every gait:
the smallest ratio of the errors at h and h/2 near the tolerance, and the worst true
error, relative to the tolerance, of a step that doubling would accept (must be <= 1);
then both steps, the table's and the measured one, on ``--check`` random gaits.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from werofi_cg.errors import SimulationError
from werofi_cg.model import steps as steps_module
from werofi_cg.model.compiled import compiled
from werofi_cg.model.fingerprint import dynamics_fingerprint
from werofi_cg.model.simulation import experiment_params, initial_state, integrate, marker_track
from werofi_cg.model.steps import DEFAULT_TOL, TABLE_PATH, doubling_estimate

UNIT_S = 0.1
KS = (2, 3, 4, 5, 6, 8, 10, 12, 15, 16, 20, 24, 30, 40, 48, 60, 80, 120)
REFERENCE_K = 240
FREQUENCY = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
AMPLITUDE = (0.005, 0.03, 0.055, 0.09, 0.14, 0.2)
BIAS = (0.0, 0.5, 1.0, math.pi / 2)
DURATION = (10.0, 30.0, 60.0)


def _track(model, p: np.ndarray, x0: np.ndarray, duration: float, k: int) -> np.ndarray:
    step = UNIT_S / k
    states = integrate(model, x0, p, step, int(round(duration / step)))
    return marker_track(model, states, p)[0]


def gait_errors(model, f: float, a: float, b: float, duration: float) -> tuple[list[float], float]:
    """Largest marker error at each k of KS against the reference (inf where the step diverges).

    Also the worst ratio of the true error to ``tol`` among the halving pairs (k, 2k) that step
    doubling would accept (DOUBLING_FACTOR x their difference within ``tol``): at most 1 when
    the doubling estimate is sound.
    """
    p = experiment_params(model, f, a, b)
    x0 = initial_state(model, p)
    ref = _track(model, p, x0, duration, REFERENCE_K)
    errors, tracks = [], {}
    for k in KS:
        try:
            tracks[k] = _track(model, p, x0, duration, k)
            errors.append(float(np.max(np.linalg.norm(tracks[k] - ref[:: REFERENCE_K // k], axis=1))))
        except SimulationError:
            errors.append(math.inf)
    worst = 0.0
    for i, k in enumerate(KS):
        if k in tracks and 2 * k in tracks:
            if doubling_estimate(tracks[k], tracks[2 * k]) <= DEFAULT_TOL:
                worst = max(worst, errors[i] / DEFAULT_TOL)
    return errors, worst


def needed(errors: list[float], tol: float) -> float:
    """The smallest k from which on every finer k is within ``tol`` (inf: none of the ladder)."""
    for i, k in enumerate(KS):
        if all(e <= tol for e in errors[i:]):
            return float(k)
    return math.inf


def check(n: int, seed: int = 0) -> dict[str, float]:
    """Worst marker error / tol of the table's and of the measured step over ``n`` random gaits.

    Gaits across MODEL.md Sec. 9's accepted range up to 6 Hz (log-uniform f and a, any bias,
    5-60 s), against a 1/1200 s run; the measured step is forced by a change of c_m of 1e-12.
    """
    import werofi_cg

    rng = np.random.default_rng(seed)
    worst = {"table": 0.0, "measured": 0.0}
    c_m = compiled().defaults()["c_m"]
    for _ in range(n):
        gait = {
            "frequency": float(np.exp(rng.uniform(np.log(0.5), np.log(6.0)))),
            "amplitude": float(np.exp(rng.uniform(np.log(0.005), np.log(0.2)))),
            "bias": float(rng.uniform(-math.pi / 2, math.pi / 2)),
            "duration": float(rng.uniform(5.0, 60.0)),
        }
        ref = werofi_cg.simulate(step=1 / 1200, **gait)
        for kind, extra in (("table", {}), ("measured", {"c_m": c_m * (1 + 1e-12)})):
            swim = werofi_cg.simulate(**gait, **extra)
            err = float(np.max(np.hypot(swim.x - ref.x, swim.y - ref.y)))
            worst[kind] = max(worst[kind], err / DEFAULT_TOL)
    return {"gaits": n, "seed": seed} | {f"worst_{k}_error_over_tol": round(v, 3) for k, v in worst.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=TABLE_PATH)
    ap.add_argument("--check", type=int, default=200, metavar="N", help="random gaits to check both steps on")
    args = ap.parse_args(argv)
    model = compiled()
    shape = (len(FREQUENCY), len(AMPLITUDE), len(BIAS), len(DURATION))
    table = np.zeros(shape)
    worst_ratio, worst_accepted = math.inf, 0.0
    start = time.perf_counter()
    for idx in itertools.product(*(range(n) for n in shape)):
        f, a, b, d = FREQUENCY[idx[0]], AMPLITUDE[idx[1]], BIAS[idx[2]], DURATION[idx[3]]
        ks = []
        for sign in (1.0, -1.0) if b else (1.0,):
            errors, accepted = gait_errors(model, f, a, sign * b, d)
            ks.append(needed(errors, DEFAULT_TOL))
            worst_accepted = max(worst_accepted, accepted)
            for i, k in enumerate(KS):  # halving pairs around the tolerance, above round-off
                j = KS.index(2 * k) if 2 * k in KS else None
                if j is not None and 1e-6 <= errors[i] <= 1e-3:
                    worst_ratio = min(worst_ratio, errors[i] / max(errors[j], 1e-300))
        table[idx] = max(ks)
        print(f"f={f:g} a={a:g} b=+-{b:.4g} D={d:g}: k={table[idx]:g}", file=sys.stderr, flush=True)
    out = {
        "what": "RK4 steps per unit_s that keep the marker within tol_m of a 1/2400 s run (bench/step_table.py)",
        "command": "python -m bench.step_table",
        "dynamics": dynamics_fingerprint(model),  # the key (werofi_cg.model.fingerprint)
        "measured_on_c_sha256": model.manifest.get("c_sha256"),
        "tol_m": DEFAULT_TOL,
        "unit_s": UNIT_S,
        "frequency_hz": list(FREQUENCY),
        "amplitude_m": list(AMPLITUDE),
        "bias_rad": list(BIAS),
        "duration_s": list(DURATION),
        "steps_per_unit": np.where(np.isfinite(table), table, 1e9).tolist(),
        "smallest_halving_ratio": round(worst_ratio, 2),
        "worst_doubling_accepted_error_over_tol": round(worst_accepted, 3),
    }
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    steps_module._table.cache_clear()  # the check below uses the table just written
    out["check"] = check(args.check)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(
        f"wrote {args.out} in {time.perf_counter() - start:.0f} s; smallest error ratio h : h/2 = {worst_ratio:.2f} "
        f"(errors 1e-6..1e-3); worst true error / tol where doubling accepts: {worst_accepted:.3f}; "
        f"random gaits: {out['check']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
