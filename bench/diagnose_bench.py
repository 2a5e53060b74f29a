"""The issue's diagnosis timing: rank six effects and confirm the top three on nine experiments.

Data: the nine identify runs of ``paper_preset()`` (30 s each, 50 Hz, 1 mm noise, seed 0, RK4
step 1/300 s) at identify_bench.TRUTH with a hidden water current u = (0.02, -0.015) m/s,
so that one candidate is real and the others are not.

Timed (werofi_cg): ``diagnose(dataset, fit_params=<baseline fit>, top=3)``, what
``python -m werofi_cg.diagnose DATA --fit FIT.json`` does after reading the fit: set up
and evaluate the baseline, score every library effect (one Jacobian with respect to all
effect parameters), refit the three best candidates, compute Delta AIC and the failure
records. diagnose refits only candidates with a predicted gain (or a significant score), so
a second row times the ranking followed by refits of the top three whatever their gain.
The baseline fit is timed separately and is not part of either.

Baseline (same run): the brute-force route without the score test, a confirming refit of
every library effect (``diagnose.refit_with`` per effect, from the same baseline fit).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.identify_bench import DATA, TRUTH
from bench.table import Row, row, yes
from werofi_cg.diagnose.ranking import linearize, score_tests
from werofi_cg.diagnose.refits import diagnose, refit_with
from werofi_cg.identify.fit import Identification
from werofi_cg.measurements.dataset import Dataset, load_dataset
from werofi_cg.measurements.synth import make_dataset, paper_preset

CURRENT = {"u_cx": 0.02, "u_cy": -0.015}
TARGET_S = 60.0  # the target for ranking six effects and confirming three (printed, never asserted)


def make_data(folder: Path) -> Dataset:
    runs = [s for s in paper_preset() if s.role == "identify"]
    out = make_dataset(
        folder / "nine-current",
        runs,
        TRUTH | CURRENT,
        noise=DATA["noise_m"],
        seed=DATA["seed"],
        rate=DATA["rate_hz"],
        duration=DATA["duration_s"],
        step=DATA["step_s"],
        name="bench-nine-current",
    )
    return load_dataset(out)


def run() -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="werofi_bench_diagnose_") as tmp:
        dataset = make_data(Path(tmp))
    print("bench: diagnose: baseline fit ...", flush=True)
    t0 = time.perf_counter()
    base = Identification(verbose=False).fit(dataset)
    fit_s = time.perf_counter() - t0
    print("bench: diagnose: ranking six effects and refitting the top three ...", flush=True)
    t0 = time.perf_counter()
    record, _, _ = diagnose(dataset, fit_params=dict(base.params_), top=3, verbose=False)
    diagnose_s = time.perf_counter() - t0
    print("bench: diagnose: ranking, then the top three refitted whatever their predicted gain ...", flush=True)
    t0 = time.perf_counter()
    probe = Identification(verbose=False).evaluate(dataset, dict(base.params_))
    forced = [refit_with(probe, dataset, entry) for entry in score_tests(probe, linearize(probe))[:3]]
    forced_s = time.perf_counter() - t0
    print("bench: diagnose: baseline route, a refit of every effect ...", flush=True)
    t0 = time.perf_counter()
    every = [refit_with(base, dataset, entry) for entry in score_tests(base, linearize(base))]
    brute_s = time.perf_counter() - t0
    refitted = [r.effect for r in record.ranking if r.refitted]
    return {
        "data": DATA | {"hidden": CURRENT, "experiments": [e.name for e in dataset.identify]},
        "baseline_fit_s": fit_s,
        "baseline_fit_status": base.status_,
        "baseline_fit_iterations": base.iterations_,
        "diagnose_s": diagnose_s,
        "forced_top3_s": forced_s,
        "refit_every_effect_s": brute_s,
        "effects": len(every),
        "forced_top3_delta_aic": [f.delta_aic for f in forced],
        "refitted": refitted,
        "best": record.best,
        "unexplained": record.unexplained,
        "ranking": [r.effect for r in record.ranking],
        "target_s": TARGET_S,
        "error_percent": record.error_percent,
        "noise_floor_percent": record.noise_floor_percent,
        "error_after_best_percent": next(
            (r.error_after_percent for r in record.ranking if r.effect == record.best), None
        ),
    }


def rows(res: dict) -> list[Row]:
    d, brute = res["diagnose_s"], res["refit_every_effect_s"]
    return [
        row("baseline fit, 9 experiments (trust region)", res["baseline_fit_s"], None, "", None),
        row(
            f"diagnose: rank {res['effects']} effects + refit top 3",
            d,
            None,
            f"refit all {res['effects']} effects {brute:.1f} s",
            brute / d,
            f"< 60 s: {yes(d < TARGET_S)}",
        ),
        row(
            "  rank + refit the top 3 even without predicted gain",
            res["forced_top3_s"],
            None,
            f"refit all {res['effects']} effects {brute:.1f} s",
            brute / res["forced_top3_s"],
            f"< 60 s: {yes(res['forced_top3_s'] < TARGET_S)}",
        ),
    ]


def notes(res: dict) -> list[str]:
    after = res["error_after_best_percent"]
    return [
        f"Diagnosis data: nine paper_preset() runs with a hidden current {res['data']['hidden']}; ranking "
        f"{', '.join(res['ranking'])}; refitted {', '.join(res['refitted'])}; best {res['best']} (error "
        f"{res['error_percent']:.2f}% -> {after if after is None else f'{after:.2f}'}%, noise floor "
        f"{res['noise_floor_percent']:.2f}%). Baseline fit: {res['baseline_fit_status']} in "
        f"{res['baseline_fit_iterations']} iterations."
    ]
