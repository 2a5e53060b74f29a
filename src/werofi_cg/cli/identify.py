"""``python -m werofi_cg.identify [DATASET] --out DIR``: fit the model to tracked swims (Eq. 22).

Fits the eight hydrodynamic parameters of MODEL.md Sec. 4 (and any effect
parameters given with --free) to the identify-role experiments of DATASET
(DATA.md format; default: the bundled demo), then reports every experiment's
error, identify and validate alike, with 95% intervals, correlations and the
noise floor. Writes DIR/fit.json, DIR/correlation.csv, DIR/errors.png and one
DIR/experiment_<name>.png per experiment.
"""

from __future__ import annotations

import sys
from pathlib import Path

from werofi_cg.cli.common import Parser
from werofi_cg.cli.simulate import parse_sets
from werofi_cg.errors import UsageError
from werofi_cg.identify.fit import OBJECTIVES, SOLVERS, FitError, Identification
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import DEMO
from werofi_cg.report.fit_report import check_out, summary, write_fit


def parse_bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for item in items:
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not (sep and sep2 and name):
                raise ValueError
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise UsageError(f"--bounds {item!r}: expected NAME=LOWER:UPPER, e.g. --bounds c_d0=0.1:5") from None
    return out


def parse_names(items: list[str]) -> list[str]:
    return [n.strip() for item in items for n in item.split(",") if n.strip()]


def build_parser() -> Parser:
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
    ap.add_argument("--multistart", type=int, default=0, metavar="N", help="extra random starts (default 0)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    ap.add_argument("--step", type=float, default=1 / 300, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing DIR/fit.json")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.multistart < 0:
        raise UsageError("--multistart must be >= 0")
    out = check_out(Path(args.out), args.force)
    dataset = load_dataset(args.dataset if args.dataset else DEMO)
    fit = Identification(
        extra_free=parse_names(args.free),
        fix=parse_sets(args.fix),
        objective=args.objective,
        step=args.step,
        solver=args.solver,
        multistart=args.multistart,
        seed=args.seed,
        bounds=parse_bounds(args.bounds),
        start=parse_sets(args.start),
        verbose=not args.quiet,
    )
    fit.check()
    print(
        f"identifying {', '.join(fit.free)} on {len(dataset.identify)} experiments of "
        f"'{dataset.name}' ({len(dataset.validate)} held out)",
        file=sys.stderr,
    )
    try:
        fit.fit(dataset)
    except FitError as exc:
        sys.stderr.write(f"identify: error: {exc}\n")
        return 1
    write_fit(out, fit, args.force)
    print(summary(fit))
    print(f"\nwrote {out}/fit.json, correlation.csv, errors.png and {len(fit.experiments_)} experiment plots")
    return 0
