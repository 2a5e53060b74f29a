"""``python -m bench.calibrate_diagnosis``: does ``distinguishable`` keep its promise?

For every library effect (and none), synthetic data like tests/test_diagnose.py's (three
straight runs at three headings and a turn, 15 s, 50 Hz, 1 mm noise, seed 5) made with the
effect on at its typical value; ``diagnose(top=3)``; one line per effect with the predicted
Delta AIC at the typical value (linearised, ranking.py), the detection probability, and what
the confirming refit reached. Prints a table; asserts nothing.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from bench.table import table
from werofi_cg.diagnose.refits import diagnose
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.compiled import compiled

TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
RUNS = [
    Spec("f1.50", 1.5, heading=0.0),
    Spec("f2.25", 2.25, heading=2.1),
    Spec("f3.00", 3.0, heading=4.2),
    Spec("turn", 2.0, b=0.47, heading=1.0),
]


def main() -> int:
    model = compiled()
    rows = []
    for effect in [*model.effects, None]:
        params = {p: model.param_info[p].typical for p in model.effects[effect]} if effect else {}
        with tempfile.TemporaryDirectory() as tmp:
            ds = load_dataset(make_dataset(Path(tmp) / "set", RUNS, TRUTH | params, noise=0.001, seed=5, duration=15.0))
        record, _, _ = diagnose(ds, top=3, verbose=False)
        row = next((r for r in record.ranking if r.effect == effect), None)
        if row is None:
            rows.append(("none", "", "", "", "", "", str(record.best)))
        else:
            daic = "" if row.delta_aic is None else f"{row.delta_aic:.1f}"
            rows.append(
                (
                    effect,
                    ", ".join(f"{k}={v:g}" for k, v in params.items()),
                    f"{row.typical_delta_aic:.1f}",
                    f"{row.detection_probability:.2f}",
                    "yes" if row.distinguishable else "no",
                    daic,
                    str(record.best),
                )
            )
        print(
            table(
                rows[-1:],
                ("effect", "on at", "predicted dAIC", "P(detect)", "distinguishable", "refit dAIC", "best"),
                right=(2, 3, 5),
            ).splitlines()[-1],
            flush=True,
        )
    print()
    print(
        table(
            rows,
            ("effect", "on at", "predicted dAIC", "P(detect)", "distinguishable", "refit dAIC", "best"),
            right=(2, 3, 5),
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
