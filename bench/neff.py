"""The diagnosis's n_eff against the intervals' scale: ``python -m bench.neff [--sets 8]``.

Why: Delta AIC and the detection probability (diagnose/ranking.py) scale the Laplace
likelihood ratio of Eq. 22 by ``effective_samples``, the samples over the residuals'
long-run variance inflation (Bartlett over 0.25 s). The scale that makes the likelihood
ratio's curvature match the calibrated sandwich along parameter k (profile.py) is
kappa_k S_min, kappa_k = (H^-1)_kk / (H^-1 B H^-1)_kk. This prints both for the coverage
study's sets with lateral added mass hidden and freed (c_m, c_d3, K_s, c_my free), and
their ratio for c_my: above 1, ``effective_samples`` overstates the information.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from bench.coverage import draw_set, run_specs

FREE = ("c_m", "c_d3", "K_s", "c_my")


def one(index: int, seed: int) -> tuple[float, float]:
    """effective_samples and kappa S_min of c_my for set ``index``."""
    from werofi_cg.diagnose.ranking import effective_samples
    from werofi_cg.identify.fit import Identification
    from werofi_cg.identify.runs import speed_noise
    from werofi_cg.identify.uncertainty import blocks, sandwich
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import make_dataset

    truth, runs, noise_seed = draw_set(index, seed, FREE)
    specs = run_specs(runs)
    tmp = Path(tempfile.mkdtemp(prefix="neff-"))
    try:
        ds = load_dataset(make_dataset(tmp / "set", specs, truth, noise=0.001, seed=noise_seed, duration=10.0))
        fix = {n: v for n, v in truth.items() if n not in FREE}
        fit = Identification(fix=fix, extra_free=["c_my"], verbose=False).fit(ds)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    groups, rates = blocks(fit.setups_)
    res = fit.residuals()
    c = fit.problem_.weights / fit.problem_.weights.sum()
    noise = np.concatenate([speed_noise(s) for s in fit.setups_])
    parts = sandwich(fit.jacobian_, res, c, groups, rates, True, noise, fit.setups_)
    h_inv = np.linalg.pinv(parts.hessian)
    k = fit.names_.index("c_my")
    kappa = h_inv[k, k] / (h_inv @ parts.score @ h_inv)[k, k]
    return effective_samples(res, groups, rates), float(kappa * (c @ np.abs(res)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.neff", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2024)
    a = ap.parse_args(argv)
    ratios = []
    print("| set | effective_samples | kappa S_min (c_my) | ratio |\n|---|---|---|---|")
    for i in range(a.sets):
        n_eff, scale = one(i, a.seed)
        ratios.append(n_eff / scale)
        print(f"| {i} | {n_eff:.0f} | {scale:.0f} | {n_eff / scale:.2f} |")
    print(f"\nratio: median {np.median(ratios):.2f}, range {min(ratios):.2f}-{max(ratios):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
