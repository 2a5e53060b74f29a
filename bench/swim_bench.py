"""Swims at the tolerance-controlled step (part of ``make bench``; model/steps.py).

1. One 10 s swim at 2 Hz and 8.5 cm, and at 5 Hz, through the public ``werofi_cg.simulate()``
   at its default tolerance (0.1 mm): its time, the step it chose and where from, its
   marker's largest distance from a 1/1200 s run, and the bare ``simulate_steps`` call at
   the same step in the same loop (the public call's overhead).
2. 1000 swims of 10 s at 1..3 Hz and 8.5 cm, each at the step its gait needs for 0.1 mm,
   on two threads (the C loop releases the GIL) against the same serially; the end states
   must be identical.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import werofi_cg
from bench.table import BLANK, Row, row, yes
from bench.timing import fmt_time, from_seconds
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import experiment_params, initial_state, swim_step
from werofi_cg.model.steps import DEFAULT_TOL

DURATION = 10.0
BATCH = 1000
TARGETS = {"swim_s": 1e-3, "speedup": 1000.0, "public_over_bare": 1.2, "batch_s": 0.6}


def _swim(model: CompiledModel, frequency: float) -> dict[str, object]:
    p = experiment_params(model, frequency, 0.085, 0.0)
    x0 = initial_state(model, p)
    swim = werofi_cg.simulate(frequency=frequency, duration=DURATION)
    ref = werofi_cg.simulate(frequency=frequency, duration=DURATION, step=1 / 1200)
    n = math.ceil(DURATION / swim.step - 1e-9)
    bare, public = [], []
    for _ in range(60):  # alternating, so drift in the machine's load hits both alike
        start = time.perf_counter()
        model.simulate_steps(x0, p, swim.step, n)
        middle = time.perf_counter()
        werofi_cg.simulate(frequency=frequency, duration=DURATION)
        bare.append(middle - start)
        public.append(time.perf_counter() - middle)
    return {
        "frequency_hz": frequency,
        "step_s": swim.step,
        "step_source": swim.step_source,
        "steps": n,
        "marker_error_m": float(np.max(np.hypot(swim.x - ref.x, swim.y - ref.y))),
        "public": from_seconds(public).as_dict(),
        "bare": from_seconds(bare).as_dict(),
    }


def _batch(model: CompiledModel, repeats: int = 5) -> dict[str, object]:
    ps = [experiment_params(model, float(f), 0.085, 0.0) for f in np.linspace(1.0, 3.0, BATCH)]
    x0s = [initial_state(model, p) for p in ps]
    steps = [swim_step(model, p, x0, DURATION, DEFAULT_TOL, None) for p, x0 in zip(ps, x0s)]

    def one(i: int) -> np.ndarray:
        traj, _ = model.simulate_steps(x0s[i], ps[i], steps[i][0], math.ceil(DURATION / steps[i][0] - 1e-9))
        return traj[-1].copy()  # the end state only: 1000 trajectories would not fit the cache

    t_ser, t_par, ends = [], [], {}
    for _ in range(repeats):
        for name, times in (("serial", t_ser), ("parallel", t_par)):
            start = time.perf_counter()
            if name == "serial":
                ends[name] = [one(i) for i in range(BATCH)]
            else:
                with ThreadPoolExecutor(2) as pool:
                    ends[name] = list(pool.map(one, range(BATCH)))
            times.append(time.perf_counter() - start)
    return {
        "swims": BATCH,
        "sources": sorted({s for _, s in steps}),
        "mean_step_s": float(np.mean([h for h, _ in steps])),
        "serial": from_seconds(t_ser).as_dict(),
        "parallel": from_seconds(t_par).as_dict(),
        "identical": all(np.array_equal(a, b) for a, b in zip(ends["serial"], ends["parallel"], strict=True)),
    }


def run(model: CompiledModel) -> dict[str, object]:
    return {"swims": [_swim(model, f) for f in (2.0, 5.0)], "batch": _batch(model)}


def rows(res: dict[str, object], baseline_s: float, baseline: str) -> list[Row]:
    """Table rows; ``baseline_s`` is the SymPy + solve_ivp 10 s swim at 2 Hz of the same run."""
    out: list[Row] = []
    for s in res["swims"]:
        pub, bare = s["public"], s["bare"]
        what = f"10 s swim, {s['frequency_hz']:g} Hz, tol 0.1 mm: simulate()"
        note = (
            f"step 1/{1 / s['step_s']:.0f} s ({s['step_source']}), marker within {1e3 * s['marker_error_m']:.3f} mm; "
            f"<= 1 ms: {yes(pub['median_s'] <= TARGETS['swim_s'])}"
        )
        if s["frequency_hz"] == 2.0:
            ratio = baseline_s / pub["median_s"]
            note += f"; >= 1000x: {yes(ratio >= TARGETS['speedup'])}"
            out.append(row(what, pub["median_s"], pub["min_s"], baseline, ratio, note))
        else:
            out.append(row(what, pub["median_s"], pub["min_s"], "", None, note))
        over = pub["median_s"] / bare["median_s"]
        out.append(
            row(
                "  the bare simulate_steps at that step",
                bare["median_s"],
                bare["min_s"],
                f"simulate() {fmt_time(pub['median_s'])}",
                over,
                f"simulate() = {over:.2f}x of it, <= 1.2x: {yes(over <= TARGETS['public_over_bare'])}",
            )
        )
    bat = res["batch"]
    par, ser = bat["parallel"], bat["serial"]
    out += [
        BLANK,
        row(
            f"{bat['swims']} swims x 10 s at 0.1 mm, 2 threads",
            par["median_s"],
            par["min_s"],
            f"serially {fmt_time(ser['median_s'])}",
            ser["median_s"] / par["median_s"],
            f"mean step 1/{1 / bat['mean_step_s']:.0f} s; identical: {bat['identical']}; "
            f"<= 0.6 s: {yes(par['median_s'] <= TARGETS['batch_s'])}",
        ),
    ]
    return out
