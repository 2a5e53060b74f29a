"""``python -m werofi_cg.identify [DATASET] --out DIR``: fit the model to tracked swims (Eq. 22).

Fits the eight hydrodynamic parameters of MODEL.md Sec. 4 (and any effect
parameters given with --free) to the identify-role experiments of DATASET
(DATA.md format; default: the bundled demo), then reports every experiment's
error, identify and validate alike, with 95% intervals, correlations and the
noise floor. Writes DIR/fit.json, DIR/correlation.csv, DIR/errors.png and one
DIR/experiment_<name>.png per experiment; with --compare OTHER_FIT.json (a fit of
the same data set, e.g. one without an effect you added), also DIR/compare_*.png: the
error per run, the worst run's speed, the residual over the tail-beat phase and the
parameters with their intervals, before (OTHER_FIT.json) and after (this fit).
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING

from werofi_cg import limits
from werofi_cg.cli.common import (
    Parser,
    add_effects_option,
    add_step_options,
    check_step_options,
    parse_sets,
    select_model,
)
from werofi_cg.errors import UsageError
from werofi_cg.identify.options import OBJECTIVES, SOLVERS
from werofi_cg.numbers import parse_number
from werofi_cg.outputs import check_folder, claim

MIN_REPLICATES = 20  # identify.bootstrap.MIN_REPLICATES (not imported here: the CLI checks before the heavy imports)

if TYPE_CHECKING:
    from werofi_cg.measurements.dataset import Dataset
    from werofi_cg.model.compiled import CompiledModel

# Set for every experiment from the data set's manifest: a --fix of them would be overridden
# (the marker) or would override each experiment's own frequency, amplitude and bias.
FROM_MANIFEST = {
    "marker_x": "the marker comes from the data set's manifest (key 'marker', default [0.1315, 0.0])",
    "marker_y": "the marker comes from the data set's manifest (key 'marker', default [0.1315, 0.0])",
    **dict.fromkeys(
        ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2"),
        "each experiment's CPG comes from the data set's manifest (frequency_hz, amplitude_m or gamma, bias_rad)",
    ),
}


def parse_bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    """``NAME=LO:HI`` pairs of --bounds; each name once."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not (sep and sep2 and name):
                raise ValueError
            pair = (parse_number(lo, "--bounds", True), parse_number(hi, "--bounds", True))  # ASCII numbers or inf
        except ValueError:
            raise UsageError(f"--bounds {item!r}: expected NAME=LOWER:UPPER, e.g. --bounds c_d0=0.1:5") from None
        if name.strip() in out:
            raise UsageError(f"--bounds {name.strip()}: given twice")
        out[name.strip()] = pair
    return out


def parse_names(items: list[str]) -> list[str]:
    """Names of --free, comma-separated or repeated, in order, each once."""
    names = [n.strip() for item in items for n in item.split(",") if n.strip()]
    return list(dict.fromkeys(names))


def check_options(
    model: CompiledModel,
    dataset: Dataset,
    free: list[str],
    fix: dict[str, float],
    bounds: dict[str, tuple[float, float]],
    start: dict[str, float],
) -> None:
    """Refuse every option that would be ignored or contradicted, before any work.

    identify.fit.free_bounds checks the names of --free and the values of --bounds and
    --start of free parameters; it silently skips --bounds/--start of other names and a
    --fix that is also --free (the fix wins), so those are checked here.
    """
    from werofi_cg.identify.fit import BASELINE

    known = ", ".join(model.param_names)
    for name in fix:
        if name in free:
            raise UsageError(f"--fix {name}: also given to --free; a parameter is either fitted or fixed")
        if name in FROM_MANIFEST:
            raise UsageError(f"--fix {name}: {FROM_MANIFEST[name]}; change it there, not with --fix")
        set_by = [e.name for e in dataset.experiments if name in e.cpg]
        if set_by:
            raise UsageError(f"--fix {name}: the data set's manifest sets it for experiment {set_by[0]!r}")
    fitted = [n for n in BASELINE if n not in fix] + [n for n in free if n not in BASELINE]
    for option, table in (("--bounds", bounds), ("--start", start)):
        for name in table:
            if name not in model.param_info:
                raise UsageError(f"{option} {name}: unknown parameter; known: {known}")
            if name in fix:
                raise UsageError(f"{option} {name}: the parameter is fixed by --fix, not fitted")
            if name not in fitted:
                raise UsageError(
                    f"{option} {name}: not a fitted parameter (fitted: {', '.join(fitted)}); add --free {name}"
                )
    for name, (lo, hi) in bounds.items():
        minimum = model.param_info[name].minimum
        if math.isnan(lo) or math.isnan(hi) or lo < minimum:
            raise UsageError(f"--bounds {name}={lo:g}:{hi:g}: the lower bound must be a number >= {minimum:g}")


def build_parser() -> Parser:
    """The command line of ``python -m werofi_cg.identify``.

    Over 60 lines: one argparse call per option, each with its help.
    """
    ap = Parser(
        prog="python -m werofi_cg.identify",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=__doc__.split("\n\n", 1)[1],
    )
    ap.add_argument("dataset", nargs="?", help="data set folder or dataset.toml (default: the bundled demo)")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    ap.add_argument(
        "--free",
        action="append",
        default=[],
        metavar="NAME[,NAME]",
        help="also identify these effect parameters (e.g. --free u_cx,u_cy)",
    )
    ap.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="hold a parameter at a value instead of fitting it",
    )
    ap.add_argument(
        "--start",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="start value (default MODEL.md Sec. 4: Table III's lambda_0)",
    )
    ap.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI", help="override bounds")
    ap.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="l1",
        help="l1: Eq. 22 (default); lsq: squared speed error; lsq-position: squared position error",
    )
    ap.add_argument(
        "--solver",
        choices=SOLVERS,
        default="trust-region",
        help="trust-region: Gauss-Newton with exact LP/least-squares steps, one simulation Jacobian "
        "per step (default); ipopt: the whole NLP by Ipopt (slower, a cross-check)",
    )
    ap.add_argument(
        "--multistart",
        type=int,
        default=0,
        metavar="N",
        help="N extra starts: the lowest of max(64, 16 N) (rounded up to a power of two) Sobol points screened "
        "over the bounds, log-uniform where the lower bound is positive (one simulation each); the lowest "
        "optimum is kept (default 0)",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the multistart's screen and of the bootstrap's noise")
    ap.add_argument(
        "--bootstrap",
        type=int,
        default=0,
        metavar="N",
        help="95%% intervals from N parametric bootstrap refits (simulate from the fit, new camera noise, refit; "
        "studentized, on a variance-stabilised scale for positive parameters; N >= 100 recommended, 20-99 warn; "
        "coverage: README, Uncertainty)",
    )
    ap.add_argument(
        "--workers", type=int, metavar="N", help="local processes for --multistart/--bootstrap (default: all cores)"
    )
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run --multistart/--bootstrap on Dask (ADDRESS or local:N)")
    ap.add_argument(
        "--compare",
        metavar="OTHER_FIT.json",
        help="also draw this fit against OTHER_FIT.json, a fit of the same data set (e.g. one without the effect "
        "you added): compare_errors, compare_speed, compare_phase and compare_parameters (.png) in DIR",
    )
    ap.add_argument(
        "--intervals",
        choices=("linear", "auto", "profile"),
        default="linear",
        help="95%% intervals: linear (default, the sandwich covariance; fit.json's why_not_linear names those that "
        "fail the checks auto applies); auto: the calibrated L1 sandwich and "
        "profile-likelihood intervals where a linear one fails its checks; profile: profiles for all "
        "(fit.json says which kind each is; a profile below the optimum restarts the fit, so the estimate can "
        "move). With all eight free use profile: linear under-covers K_s there",
    )
    ap.add_argument(
        "--no-noise-bias",
        dest="noise_bias",
        action="store_false",
        help="compare with the simulated speed as it is, not as the camera's noise biases the measured one "
        "(the fits before this option; their estimates are biased, see README: Identify)",
    )
    add_effects_option(ap)
    add_step_options(ap)
    ap.add_argument(
        "--force", action="store_true", help="replace the outputs of an earlier identify run in DIR (only those)"
    )
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.common.run`).

    Over 60 lines: every option is checked here, before the claim and the fit, in order.
    """
    args = build_parser().parse_args(argv)
    check_step_options(args)
    if args.multistart < 0:
        raise UsageError("--multistart must be >= 0")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.bootstrap != 0 and args.bootstrap < MIN_REPLICATES:
        raise UsageError(f"--bootstrap {args.bootstrap}: expected 0 (none) or at least {MIN_REPLICATES} refits")
    limits.check_repeats(args.multistart, args.bootstrap)  # bounded before any work (werofi_cg.limits)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected at least 1")
    for option, value in (("--workers", args.workers), ("--scheduler", args.scheduler)):
        if value is not None and args.multistart == 0 and args.bootstrap == 0:
            raise UsageError(f"{option}: nothing to run on it; it takes effect with --multistart N or --bootstrap N")
    if args.compare is not None and not args.compare.strip():
        raise UsageError("--compare '': empty path; name a fit.json")
    out = check_folder(args.out)
    free, fix, start = parse_names(args.free), parse_sets(args.fix, "--fix"), parse_sets(args.start, "--start")
    bounds = parse_bounds(args.bounds)
    if args.multistart:
        from werofi_cg.identify.options import check_screen_box

        check_screen_box((name, lo, hi) for name, (lo, hi) in bounds.items())
    # The heavy imports (casadi, the compiled model) after the cheap checks and inside run().
    from werofi_cg.identify.fit import FitError, Identification
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import DEMO
    from werofi_cg.model.compiled import compiled
    from werofi_cg.report.compare_fits import COMPARE_FILES, evaluate_other, write_comparison
    from werofi_cg.report.fit_report import fit_files, summary, write_fit_files
    from werofi_cg.sweep.executor import make_executor

    provenance = select_model(args.effects, quiet=args.quiet)
    dataset = load_dataset(args.dataset if args.dataset else DEMO)
    model = compiled()
    check_options(model, dataset, free, fix, bounds, start)
    fit = Identification(
        extra_free=free,
        fix=fix,
        objective=args.objective,
        step=args.step,
        step_tol=args.tol,
        solver=args.solver,
        multistart=args.multistart,
        seed=args.seed,
        bounds=bounds,
        start=start,
        verbose=not args.quiet,
        intervals=args.intervals,
        noise_bias=args.noise_bias,
        bootstrap=args.bootstrap,
    )
    fit.check(model)
    # The other fit is checked against this data set and model before the fit starts (compare_fits.py).
    other = evaluate_other(args.compare, dataset, model) if args.compare is not None else None
    # Before the claim: an unreachable --scheduler is a usage error, not a half-written folder.
    repeated = args.multistart > 0 or args.bootstrap > 0
    executor = make_executor(args.scheduler, args.workers, "spawn") if repeated else None
    expected = fit_files([e.name for e in dataset.experiments]) + (list(COMPARE_FILES) if other else [])
    with claim(out, "identify", args.force, expected) as claimed:
        for warning in dataset.warnings:  # once every check has passed: a refusal stays one line
            print(f"identify: warning: {warning}", file=sys.stderr)
        print(
            f"identifying {', '.join(fit.free)} on {len(dataset.identify)} experiments of "
            f"'{dataset.name}' ({len(dataset.validate)} held out)",
            file=sys.stderr,
        )
        try:
            fit.fit(dataset, model, executor)
        except FitError as exc:
            sys.stderr.write(f"identify: error: {exc}\n")
            return 1
        finally:
            if executor is not None:
                executor.close()
        write_fit_files(claimed.staging, fit, provenance, dataset.warnings)
        said = write_comparison(claimed.staging, other, fit, model) if other is not None else []
        claimed.publish()
    print("\n\n".join([summary(fit), *(["\n".join(said)] if said else [])]))
    compared = ", compare_*.png" if said else ""
    print(f"\nwrote {out}/fit.json, correlation.csv, errors.png{compared} and {len(fit.experiments_)} experiment plots")
    return 0
