"""Other bootstrap intervals from the refits a coverage run recorded: ``python -m bench.bootstrap_variants F.json``.

Why: a bootstrap coverage run costs N refits per set (an hour for 200 sets at N = 100), and
its refits do not depend on how an interval is made from them. ``bench.coverage --intervals
bootstrap --json F`` keeps every set's refits (fit.json's ``bootstrap`` record), so each
variant's coverage over the same sets costs nothing more:

    studentized   the tool's (bootstrap.t_interval): t_b = (u_b - u) / se_b, rank tails, on
                  the variance-stabilised scale u = h(theta) the refits give
    log           studentized on u = log(theta) (the tool's before the stabilised scale)
    symmetric     |t_b| on log(theta) at rank (N + 1) 0.05 from the top, u +- q se
    natural       studentized on theta itself
    basic         t_b on log(theta) with the fit's se for every refit (the percentile of u_b - u)

each over all N refits and over the first 40 (``--first``), for a parameter with a positive
lower bound (theta itself otherwise). A second table compares the pivot at the truths with
the refits' copy of it on the tool's scale (``pivots``).

``--spread SET`` checks the bootstrap's premise on one set of the study (c_m, c_d3, K_s, c_my
free): the estimator's spread and mean linear standard error over M new data sets at the set's
truth (new noise, seeds 5000 + m), over M data sets made the same way at the estimate from the
first of them (seeds 6000 + m), and over M bootstrap refits at that estimate. The bootstrap
stands in for the estimator at the truth only if the first two agree; the last two agreeing
says its replicates are drawn right.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from werofi_cg.identify.bootstrap import (
    Z95,
    from_pivot_scale,
    on_pivot_scale,
    stabilising_power,
    t_interval,
    tail_ranks,
    usable,
)

ALPHA = 0.025  # each tail
VARIANTS = ("studentized", "log", "symmetric", "natural", "basic")


def interval(variant: str, est: float, se: float, x: np.ndarray, s: np.ndarray, bounds: tuple) -> tuple:
    """The 95% interval of ``variant`` from refits ``x`` with standard errors ``s`` (module docstring)."""
    if variant == "studentized":
        return t_interval(est, se, x, s, bounds)
    keep = usable(x, s)
    x, s = x[keep], s[keep]
    lo, hi = bounds
    if x.size < 2 or not (math.isfinite(se) and se > 0):  # as t_interval: nothing to make an interval of
        return float(lo), float(hi)
    power = 1.0 if lo > 0 and variant != "natural" else None
    u, su, ub, sb = on_pivot_scale(est, se, x, s, power)
    if variant == "basic":
        sb = np.full_like(sb, su)
    t = (ub - u) / sb
    if variant == "symmetric":
        k = max(1, math.floor((t.size + 1) * 2 * ALPHA))
        q = float(np.sort(np.abs(t))[t.size - k])
        ends = np.array([u - q * su, u + q * su])
    else:
        q_lo, q_hi = tail_ranks(np.sort(t), ALPHA)
        ends = np.array([u - q_hi * su, u - q_lo * su])
    ends = from_pivot_scale(ends, power)
    return float(np.clip(ends[0], lo, hi)), float(np.clip(ends[1], lo, hi))


def table(sets: list[dict], bounds: dict[str, tuple[float, float]], first: int) -> list[str]:
    """Markdown rows: coverage / mean width per parameter, for every variant and both N."""
    names = list(bounds)
    rows = [f"{len(sets)} sets; Z95 = {Z95:.4f}", "", "| variant | N | " + " | ".join(names) + " |"]
    rows.append("|---|---|" + "---|" * len(names))
    for variant in VARIANTS:
        for n in (None, first):
            cells = []
            for name in names:
                inside, widths = [], []
                for s in sets:
                    b = s["bootstrap"]
                    x, se_b = (np.array(b[k][name][:n]) for k in ("estimates", "standard_errors"))
                    lo, hi = interval(variant, s["estimate"][name], b["pivot_se"][name], x, se_b, bounds[name])
                    inside.append(lo <= s["truth"][name] <= hi)
                    widths.append(hi - lo)
                cells.append(f"{np.mean(inside):.3f} / {np.mean(widths):.3g}")
            size = sets[0]["bootstrap"]["converged"] if n is None else min(n, sets[0]["bootstrap"]["converged"])
            rows.append(f"| {variant} | {size} | " + " | ".join(cells) + " |")
    return rows


def pivots(sets: list[dict], bounds: dict[str, tuple[float, float]]) -> list[str]:
    """Markdown rows: the studentized pivot at the truths against the bootstrap's at the estimates.

    Per set, z = (u - u_truth) / se is the pivot the interval must hold, and t_b the refits' copy
    of it; a bootstrap that stands in for the estimator gives sd(z) over the sets equal to the
    mean over the sets of sd(t_b), and PIT = the share of t_b below z uniform on [0, 1].
    """
    rows = [
        "",
        "| parameter | sd of z at the truths | mean sd of t_b | PIT in tenths | median k of se ~ theta^k |",
        "|---|---|---|---|---|",
    ]
    for name in bounds:
        positive = bounds[name][0] > 0
        z, sd_t, pit, powers = [], [], [], []
        for s in sets:
            b = s["bootstrap"]
            x, se_b = (np.array(b[k][name], dtype=float) for k in ("estimates", "standard_errors"))
            est, se, truth = s["estimate"][name], b["pivot_se"][name], s["truth"][name]
            keep = usable(x, se_b, positive)
            x, se_b = x[keep], se_b[keep]
            if x.size < 2 or not se > 0:
                continue
            power = stabilising_power(x, se_b) if positive else None  # the tool's scale (t_interval)
            powers.append(power)
            u, su, ub, sb = on_pivot_scale(est, se, x, se_b, power)
            t = (ub - u) / sb
            z.append((u - on_pivot_scale(truth, se, x, se_b, power)[0]) / su)
            sd_t.append(np.std(t, ddof=1))
            pit.append(np.mean(t <= z[-1]))
        counts = np.histogram(pit, bins=10, range=(0.0, 1.0))[0]
        k = f"{np.median(powers):.2f}" if positive else "-"
        rows.append(f"| {name} | {np.std(z, ddof=1):.3f} | {np.mean(sd_t):.3f} | {' '.join(map(str, counts))} | {k} |")
    return rows


def spread(index: int, m: int, seed: int = 2024) -> list[str]:
    """The estimator at set ``index``'s truth, at one estimate, and the bootstrap there (module docstring)."""
    import shutil
    import tempfile

    from bench.coverage import draw_set, run_specs
    from werofi_cg.identify.fit import Identification
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import make_dataset

    free = ("c_m", "c_d3", "K_s", "c_my")
    truth, runs, _ = draw_set(index, seed, free)
    fix = {n: v for n, v in truth.items() if n not in free}
    options = Identification(fix=fix, extra_free=["c_my"], step=1 / 300, verbose=False)
    tmp = Path(tempfile.mkdtemp(prefix="spread-"))

    def fits(at: dict, first_seed: int) -> list:
        out = []
        for k in range(m):
            specs, name = run_specs(runs), tmp / f"s{first_seed + k}"
            path = make_dataset(name, specs, at, noise=0.001, seed=first_seed + k, duration=10.0, step=1 / 300)
            out.append(options.variant().fit(load_dataset(path)))
        return out

    try:
        at_truth = fits(truth, 5000)
        estimate = {**truth, **{n: at_truth[0].params_[n] for n in free}}
        at_estimate = fits(estimate, 6000)
        first = load_dataset(tmp / "s5000")
        boot = options.variant(bootstrap=m).fit(first).uncertainty_.bootstrap
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = [
        f"set {index}, over {m} data sets at the truth, {m} at the estimate from the first of them, and {m}"
        " bootstrap refits at that estimate: sd of the estimates / their mean linear standard error;"
        " sd of the pivot (u - u_centre) / se_u (log scale but for c_my, as the tool's)",
        "| parameter | truth | at the truth | estimate | at the estimate | bootstrap |",
        "|---|---|---|---|---|---|",
    ]
    for n in free:
        groups = [
            ([f.params_[n] for f in g], [f.uncertainty_.sigma[f.names_.index(n)] for f in g])
            for g in (at_truth, at_estimate)
        ]
        groups.append((boot["estimates"][n], boot["standard_errors"][n]))
        centres = (truth[n], estimate[n], estimate[n])
        cells = [_spread_cell(np.array(x), np.array(se), c, n != "c_my") for (x, se), c in zip(groups, centres)]
        lines.append(f"| {n} | {truth[n]:.4g} | {cells[0]} | {estimate[n]:.4g} | {cells[1]} | {cells[2]} |")
    return lines


def _spread_cell(x: np.ndarray, se: np.ndarray, centre: float, log: bool) -> str:
    """'sd / mean se; pivot sd' of estimates ``x`` about ``centre``."""
    t = (np.log(x) - math.log(centre)) / (se / x) if log else (x - centre) / se
    return f"{np.std(x, ddof=1):.4g} / {np.mean(se):.4g}; {np.std(t, ddof=1):.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bootstrap_variants", description=__doc__.split("\n\n")[1])
    ap.add_argument("json", type=Path, nargs="?", help="a bench.coverage --intervals bootstrap --json output")
    ap.add_argument("--first", type=int, default=40, help="also with the first N refits only (default 40)")
    ap.add_argument("--spread", type=int, metavar="SET", help="the spread check on set SET (module docstring)")
    ap.add_argument("--m", type=int, default=60, help="data sets and refits of --spread (default 60)")
    a = ap.parse_args(argv)
    if a.spread is not None:
        print("\n".join(spread(a.spread, a.m)))
        return 0
    if a.json is None:
        ap.error("name a coverage JSON, or --spread SET")
    from werofi_cg.identify.fit import free_bounds
    from werofi_cg.model.compiled import compiled

    sets = [s for s in json.loads(a.json.read_text())["sets"] if "bootstrap" in s]
    names = list(sets[0]["bootstrap"]["estimates"])
    info = free_bounds(compiled(), names, {}, {}, {})
    bounds = {n: (info[n].lower, info[n].upper) for n in names}
    print("\n".join(table(sets, bounds, a.first) + pivots(sets, bounds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
