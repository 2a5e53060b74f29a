"""Coverage of the servo loss model's 95% intervals after a real fit: ``python -m bench.servo_loss_coverage``.

Why: tests/test_servo_loss.py checks the regression alone (hydrodynamics at the truth).
Here each set is fitted first (``Identification``, the ``--free`` parameters, the rest at
the truth), so the loss fit stands on simulated torques that are off by the fit's own
error, and its intervals must carry that over (identify/servo_loss.py, propagation).
Every set: the Table III fish, 4 runs of 10 s at 50 Hz (1.5, 2, 2.5, 3 Hz, headings
drawn), 1 mm camera noise, the loss model TRUTH with 0.03 W noise on P1, P2. Prints
per loss parameter the share of intervals containing the truth and their mean width,
with and without the propagated hydrodynamic part.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

BASELINE = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s")
FREQUENCIES = (1.5, 2.0, 2.5, 3.0)
Z95 = 1.959963984540054


def one_set(index: int, seed: int, free: tuple[str, ...], folder: Path) -> dict[str, tuple[bool, float, bool, float]]:
    """Per loss parameter: (covered, width) of the total interval and of the regression's alone."""
    from werofi_cg.identify.fit import Identification
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import Spec, make_dataset
    from werofi_cg.model.compiled import compiled
    from werofi_cg.model.servo_loss import TYPICAL, ServoLoss

    truth_loss = ServoLoss(**{n: (v, v) for n, v in TYPICAL.items()})
    rng = np.random.default_rng([seed, index])
    runs = [Spec(f"f{f:.2f}", f, duration=10.0, heading=float(rng.uniform(-math.pi, math.pi))) for f in FREQUENCIES]
    out = make_dataset(
        folder / f"s{index}", runs, noise=0.001, seed=int(rng.integers(2**31)), servo_loss=truth_loss, power_noise=0.03
    )
    defaults = compiled().defaults()
    fit = Identification(fix={n: defaults[n] for n in BASELINE if n not in free}, verbose=False)
    fit.fit(load_dataset(out))
    rec = fit.servo_power_.record
    result = {}
    for name, value in truth_loss.as_dict().items():
        lo, hi = rec["ci95"][name]
        est, s_given = rec["parameters"][name], rec["sigma_given_hydrodynamics"][name]
        covered = (lo is None or lo <= value) and (hi is None or value <= hi)
        width = math.inf if lo is None or hi is None else hi - lo
        if name.startswith("eta"):  # the regression's sigma is of eta already (delta method)
            s_given = s_given or 0.0
        result[name] = (bool(covered), width, abs(est - value) <= Z95 * s_given, 2 * Z95 * s_given)
    shutil.rmtree(out)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.servo_loss_coverage", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--free", default="c_m,c_d3,K_s", help="parameters identified; the rest fixed at the truth")
    args = ap.parse_args(argv)
    free = tuple(n.strip() for n in args.free.split(",") if n.strip())
    with tempfile.TemporaryDirectory() as tmp:
        rows = [one_set(k, args.seed, free, Path(tmp)) for k in range(args.sets)]
    print(f"{args.sets} sets, free {', '.join(free)}; coverage / mean width of the 95% intervals")
    print("| parameter | with hydrodynamics propagated | regression alone |")
    print("|---|---|---|")
    for name in rows[0]:
        cov = np.mean([r[name][0] for r in rows])
        width = np.mean([r[name][1] for r in rows])
        cov_g = np.mean([r[name][2] for r in rows])
        width_g = np.mean([r[name][3] for r in rows])
        print(f"| {name} | {cov:.3f} / {width:.3g} | {cov_g:.3f} / {width_g:.3g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
