"""Coverage study of the 95% intervals: ``python -m bench.coverage [--sets 200] [--workers 2]``.

Why: an interval is only as good as the share of data sets whose truth it contains. Each
set draws a new truth (log-uniform inside TRUTH_BOX, within the identification bounds)
and new camera noise, is synthesized with ``make_dataset`` and fitted with
``Identification(intervals=...)``. Per parameter the table gives the share of 95%
intervals containing the truth and their mean width, for three intervals of the same
fit: "legacy" (the default linear form, uncertainty.gaussian_covariance: r in the score, pi/2,
Bartlett over 0.25 s), "linear" (the calibrated sandwich, uncertainty.sandwich) and the
chosen intervals ("auto": profiles where the linear ones fail their checks; "profile": all;
"bootstrap": the studentized bootstrap). With profiles, "legacy" and "linear" are those at
the optimum the profiles restarted the fit to (intervals.settle). Markdown on stdout,
everything in a JSON file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from werofi_cg.identify.starts import METHOD as STARTS_METHOD
from werofi_cg.sweep.executor import make_executor

BASELINE = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s")
# Where truths are drawn (log-uniform): inside the bounds of MODEL.md Sec. 4, away from them.
TRUTH_BOX = {
    "c_m": (0.05, 1.0),
    "c_f0": (0.03, 0.3),
    "c_f12": (0.1, 0.8),
    "c_f3": (0.1, 0.8),
    "c_d0": (0.5, 5.0),
    "c_d12": (1.0, 8.0),
    "c_d3": (0.3, 3.0),
    "K_s": (0.5, 3.0),
}
# Freed effect parameters (``--free ...,c_my``): their truths, drawn after the baseline's (log-uniform when positive).
EFFECT_BOX = {"c_my": (0.2, 1.0), "u_cx": (-0.05, 0.05), "u_cy": (-0.05, 0.05), "c_n": (1.0, 4.0)}
FREQUENCIES = (1.5, 2.5, 3.5)


# "rich" adds four runs to the four: slower and faster straight swims and two more turns, so that
# the friction coefficients are seen at other speeds and body angles (drawn after everything else).
RICH = ((1.0, 0.0), (4.0, 0.0), (3.0, -0.3), (1.5, 0.3))
# "c_f3" adds the six 30 s runs that ``design --candidates c_f3`` suggests on the four at the test
# TRUTH (tests/test_design_verify.py): (f, a, b), each with a drawn heading.
DETERMINE_CF3 = (
    (5.0, 0.09, 0.5),
    (4.0, 0.09, 0.5),
    (2.5, 0.09, 0.5),
    (4.5, 0.055, 0.5),
    (5.0, 0.09, 0.5),
    (2.5, 0.09, 0.5),
)
DETERMINE_SECONDS = 30.0


def draw_set(
    index: int, seed: int, free: tuple[str, ...], design: str = "four"
) -> tuple[dict[str, float], list[tuple], int]:
    """Truth, runs (f, a, b, heading[, duration]) and noise seed of set ``index``: reproducible from ``seed``."""
    rng = np.random.default_rng([seed, index])
    truth = {n: float(math.exp(rng.uniform(math.log(lo), math.log(hi)))) for n, (lo, hi) in TRUTH_BOX.items()}
    runs = [(f, float(rng.uniform(0.06, 0.09)), 0.0, float(rng.uniform(-math.pi, math.pi))) for f in FREQUENCIES]
    runs.append((2.0, 0.085, float(rng.choice([-0.47, 0.47])), float(rng.uniform(-math.pi, math.pi))))
    noise_seed = int(rng.integers(2**31))
    for name, (lo, hi) in EFFECT_BOX.items():  # drawn last: the baseline's draws stay those of earlier studies
        value = float(math.exp(rng.uniform(math.log(lo), math.log(hi)))) if lo > 0 else float(rng.uniform(lo, hi))
        if name in free:
            truth[name] = value
    if design == "rich":
        for f, b in RICH:
            runs.append((f, float(rng.uniform(0.055, 0.09)), b, float(rng.uniform(-math.pi, math.pi))))
    if design == "c_f3":
        for f, a, b in DETERMINE_CF3:
            runs.append((f, a, b, float(rng.uniform(-math.pi, math.pi)), DETERMINE_SECONDS))
    return truth, runs, noise_seed


def run_specs(runs: list[tuple]) -> list:
    """A set's runs (draw_set) as synth Specs; a run's fifth entry, when there, is its duration."""
    from werofi_cg.measurements.synth import Spec

    return [Spec(f"r{k}", f, a=a, b=b, heading=h, duration=(d or [None])[0]) for k, (f, a, b, h, *d) in enumerate(runs)]


def legacy_interval(fit, name: str) -> tuple[float, float]:
    """The default linear interval (uncertainty.default_covariance) of a fit made with other intervals."""
    from werofi_cg.identify.fit import free_bounds
    from werofi_cg.identify.uncertainty import assess, default_covariance

    info = free_bounds(fit.model_, fit.names_, fit.fix, fit.bounds, fit.start)
    return assess(fit.names_, fit.params_, info, default_covariance(fit)).ci95[name]


def make_set(
    folder: Path, index: int, seed: int, free: tuple[str, ...], design: str, duration: float, rate: float, step: float
) -> tuple[dict[str, float], object]:
    """Set ``index``'s truth and its data set, synthesized into ``folder`` (the same noise every time)."""
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import make_dataset

    truth, runs, noise_seed = draw_set(index, seed, free, design)
    path = make_dataset(
        folder / "set", run_specs(runs), truth, noise=0.001, seed=noise_seed, duration=duration, rate=rate, step=step
    )
    return truth, load_dataset(path)


def set_fit(truth: dict[str, float], free: tuple[str, ...], step: float, objective: str, noise_bias: bool, **options):
    """The study's fit of a set (unfitted): ``free`` fitted, every other parameter held at the truth."""
    from werofi_cg.identify.fit import Identification

    return Identification(
        fix={n: v for n, v in truth.items() if n not in free},
        extra_free=[n for n in free if n not in BASELINE],
        step=step,
        objective=objective,
        noise_bias=noise_bias,
        verbose=False,
        **options,
    )


def one_set(args: tuple) -> dict:
    """Synthesize and fit one set; the three intervals of every free parameter."""
    index, seed, free, duration, rate, step, intervals, *rest = args
    objective = rest[0] if rest else "l1"
    noise_bias = bool(rest[1]) if len(rest) > 1 else True
    refit = rest[3] if len(rest) > 3 else None  # an effect: fitted as the diagnosis's refit of it
    design = rest[4] if len(rest) > 4 else "four"
    multistart = int(rest[5]) if len(rest) > 5 else 0
    tmp = Path(tempfile.mkdtemp(prefix="coverage-"))
    try:
        truth, ds = make_set(tmp, index, seed, free, design, duration, rate, step)
        t0 = time.perf_counter()
        fix = {n: v for n, v in truth.items() if n not in free}
        replicates = int(rest[2]) if len(rest) > 2 and intervals == "bootstrap" else 0
        if refit is not None:  # the diagnosis's path: a baseline without the effect, then refits.refit_with
            fit = _refit(ds, fix, refit, step, intervals, replicates, objective, noise_bias)
            seconds = time.perf_counter() - t0
            return _record(index, truth, fit, seconds)
        fit = set_fit(
            truth,
            free,
            step,
            objective,
            noise_bias,
            intervals="linear" if intervals == "bootstrap" else intervals,
            bootstrap=replicates,
            multistart=multistart,
        ).fit(ds)
        seconds = time.perf_counter() - t0
    except Exception as exc:  # a failed fit is reported, never silently dropped
        return {"index": index, "error": f"{type(exc).__name__}: {exc}"}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _record(index, truth, fit, seconds)


def _refit(ds, fix: dict, effect: str, step: float, intervals: str, replicates: int, objective, noise_bias):
    """The baseline fitted without ``effect``, then refitted with it as ``diagnose`` does (refits.refit_with)."""
    from werofi_cg.diagnose.ranking import linearize, score_tests
    from werofi_cg.diagnose.refits import refit_with
    from werofi_cg.identify.fit import Identification

    effect_params = set(ds_effects(effect))
    fix = {n: v for n, v in fix.items() if n not in effect_params}
    kind = "linear" if intervals == "bootstrap" else intervals
    base = Identification(fix=fix, step=step, intervals=kind, objective=objective, noise_bias=noise_bias, verbose=False)
    base.fit(ds)
    base.bootstrap = replicates  # the refit's intervals only (refit_with derives the refit from base.variant)
    entry = next(e for e in score_tests(base, linearize(base)) if e.effect == effect)
    return refit_with(base, ds, entry).fit


def ds_effects(effect: str) -> tuple[str, ...]:
    """The parameters of a library effect."""
    from werofi_cg.model.compiled import compiled

    return tuple(compiled().effects[effect])


def _record(index: int, truth: dict, fit, seconds: float) -> dict:
    """One set's row: truth, estimate, costs and every free parameter's intervals."""
    unc = fit.uncertainty_
    cost = fit.profile_cost_
    row = {
        "index": index,
        "truth": truth,
        "estimate": dict(fit.params_),
        "seconds": seconds,
        "fit_seconds": fit.solve_seconds_,
        "profile_seconds": cost.seconds if cost else 0.0,
        "profile_refits": cost.refits if cost else 0,
        "restarts": fit.restarts_,
        "best_start": fit.best_start_,
        "objective": fit.objective_value_,  # bench.coverage_pair: which study's fit went deeper
        "error_percent": fit.error_percent_,
        "noise_floor_percent": fit.noise_floor_percent_,
        "intervals": {
            n: {
                "legacy": list(legacy_interval(fit, n)),
                "linear": list(unc.linear_ci95[n]),
                "chosen": list(unc.ci95[n]),
                "kind": unc.kind[n],
            }
            for n in fit.names_
        },
    }
    if unc.bootstrap:  # the refits and the pivot: other bootstrap intervals, offline
        row["bootstrap"] = dict(unc.bootstrap)
    return row


def covers(record: dict, name: str, which: str = "chosen") -> bool:
    """Whether set ``record``'s interval ``which`` of ``name`` contains its truth."""
    lo, hi = record["intervals"][name][which]
    return lo <= record["truth"][name] <= hi


def summarise(results: list[dict], free: tuple[str, ...]) -> dict:
    """Coverage and mean width per parameter and interval."""
    ok = [r for r in results if "error" not in r]
    table = {}
    for n in free:
        row = {}
        for which in ("legacy", "linear", "chosen"):
            inside = [covers(r, n, which) for r in ok]
            widths = [r["intervals"][n][which][1] - r["intervals"][n][which][0] for r in ok]
            row[which] = {"coverage": float(np.mean(inside)), "mean_width": float(np.mean(widths))}
        row["profiled_share"] = float(np.mean([r["intervals"][n]["kind"] == "profile" for r in ok]))
        row["kinds"] = sorted({r["intervals"][n]["kind"] for r in ok})
        table[n] = row
    return {"sets": len(ok), "failed": len(results) - len(ok), "table": table}


def markdown(summary: dict, settings: dict) -> str:
    lines = [
        f"{summary['sets']} sets ({summary['failed']} failed fits), {settings['describe']}",
        "",
        "| parameter | legacy linear: coverage | width | fit's linear (auto: sandwich): coverage | width "
        "| chosen: coverage | width | profiled | kind |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for n, row in summary["table"].items():
        cells = [f"{row[w]['coverage']:.3f} | {row[w]['mean_width']:.4g}" for w in ("legacy", "linear", "chosen")]
        kinds = ", ".join(row["kinds"])
        lines.append(f"| {n} | " + " | ".join(cells) + f" | {row['profiled_share']:.0%} | {kinds} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.coverage", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--free", default=",".join(BASELINE), help="parameters identified; the rest fixed at the truth")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--step", type=float, default=1 / 300)
    ap.add_argument("--intervals", default="auto", choices=("linear", "auto", "profile", "bootstrap"))
    ap.add_argument("--bootstrap", type=int, default=40, metavar="N", help="refits per set with --intervals bootstrap")
    ap.add_argument("--objective", default="l1", choices=("l1", "lsq", "lsq-position"))
    ap.add_argument(
        "--no-noise-bias", dest="noise_bias", action="store_false", help="fit with Identification(noise_bias=False)"
    )
    ap.add_argument(
        "--refit",
        metavar="EFFECT",
        help="fit the baseline without EFFECT (its parameters in --free), then refit with it as diagnose does",
    )
    ap.add_argument(
        "--design",
        default="four",
        choices=("four", "rich", "c_f3"),
        help="four runs, eight (RICH), or the four and six 30 s runs that determine c_f3 (DETERMINE_CF3)",
    )
    ap.add_argument("--multistart", type=int, default=0, metavar="N", help="extra starts per fit (identify's screen)")
    ap.add_argument("--json", default="out/coverage.json", help="everything, rewritten after every round of sets")
    ap.add_argument(
        "--resume",
        metavar="JSON",
        help="an earlier run's --json with the same settings: its sets are kept and only the missing ones run",
    )
    a = ap.parse_args(argv)
    if a.refit and a.multistart:  # the diagnosis's refits start from the baseline, never from a screen
        ap.error("--multistart: not with --refit, whose refits start from the baseline fit as diagnose's do")
    free = tuple(n.strip() for n in a.free.split(",") if n.strip())
    earlier, earlier_wall = _resumed(a, ap) if a.resume else ([], 0.0)
    done = {r["index"] for r in earlier}
    jobs = [
        (
            i,
            a.seed,
            free,
            a.duration,
            a.rate,
            a.step,
            a.intervals,
            a.objective,
            a.noise_bias,
            a.bootstrap,
            a.refit,
            a.design,
            a.multistart,
        )
        for i in range(a.sets)
        if i not in done
    ]
    t0 = time.perf_counter()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    executor = make_executor(None, a.workers, "spawn")  # the sweep's executor (identify's start method)
    results = [r for r in earlier if r["index"] < a.sets]
    try:
        for k in range(0, len(jobs), 2 * a.workers):  # in rounds: a progress line, and a file an interruption keeps
            results += executor.map(one_set, jobs[k : k + 2 * a.workers])
            sys.stderr.write(f"\r  {len(results)}/{a.sets} sets ({time.perf_counter() - t0:.0f} s)")
            _write(a, free, results, earlier_wall + time.perf_counter() - t0)
    finally:
        executor.close()
    sys.stderr.write("\n")
    text = _write(a, free, results, earlier_wall + time.perf_counter() - t0)
    sys.stdout.write(text)
    return 0


# The settings a resumed run must share with the one it resumes (everything that changes a set's result).
SAME = ("seed", "free", "duration", "rate", "step", "intervals", "bootstrap", "objective", "noise_bias", "refit")
# Older files lack these; "starts" is the multistart's method (identify/starts.py), random before the screen.
SAME_OR_DEFAULT = {"design": "four", "multistart": 0, "starts": "random"}


def _resumed(a: argparse.Namespace, ap: argparse.ArgumentParser) -> tuple[list[dict], float]:
    """The sets of ``--resume`` and its wall time; an error (exit 2) if it was run with other settings."""
    try:
        old = json.loads(Path(a.resume).read_text())
        settings, sets = old["settings"], old["sets"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        ap.error(f"--resume {a.resume}: not a bench.coverage --json file ({exc})")
    mine = vars(a) | {"starts": STARTS_METHOD}
    differ = [k for k in SAME if settings.get(k) != mine[k]]
    differ += [k for k, d in SAME_OR_DEFAULT.items() if settings.get(k, d) != mine[k]]
    if not a.multistart and "starts" in differ:  # no extra start, so their method changes nothing
        differ.remove("starts")
    if differ:
        got = ", ".join(
            f"{'--' + k.replace('_', '-') if k in vars(a) else k} {settings.get(k, SAME_OR_DEFAULT.get(k))}"
            for k in differ
        )
        ap.error(f"--resume {a.resume}: it was run with {got}; give the same options (and code) to resume it")
    return [r for r in sets if "error" not in r], float(settings.get("wall_seconds", 0.0))


def _write(a: argparse.Namespace, free: tuple[str, ...], results: list[dict], wall: float) -> str:
    """The JSON file (replaced whole, never half-written) and the markdown table of the sets so far."""
    settings = {
        "describe": f"{len(FREQUENCIES) + 1} runs of {a.duration:g} s at {a.rate:g} Hz (f = "
        f"{', '.join(f'{f:g}' for f in FREQUENCIES)} Hz and a 2 Hz turn"
        + (", and 1, 4 Hz straight, 3 Hz b=-0.3, 1.5 Hz b=0.3" if a.design == "rich" else "")
        + (", and six 30 s runs at b = 0.5 (DETERMINE_CF3)" if a.design == "c_f3" else "")
        + f"), 1 mm noise, free: {', '.join(free)}"
        + (f", refitted with {a.refit} as diagnose does" if a.refit else "")
        + "; "
        f"objective={a.objective}, intervals={a.intervals}"
        + (f" ({a.bootstrap} refits)" if a.intervals == "bootstrap" else "")
        + (f", {a.multistart} extra starts per fit" if a.multistart else "")
        + f"; {wall:.0f} s on {a.workers} workers",
        **vars(a),
        "starts": STARTS_METHOD,
        "truth_box": TRUTH_BOX,
        "wall_seconds": wall,
    }
    results = sorted(results, key=lambda r: r["index"])
    summary = summarise(results, free)
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(out.name + ".part")
    part.write_text(json.dumps({"settings": settings, "summary": summary, "sets": results}, indent=1))
    part.replace(out)
    return markdown(summary, settings)


if __name__ == "__main__":
    raise SystemExit(main())
