"""``python -m werofi_cg.diagnose [DATASET] [--fit FIT.json] --out DIR``: where the model fails, and why.

Fits the baseline model first (or takes the parameters of --fit), then:

1. Where it fails: the error table, error against frequency, amplitude, bias and
   heading, residual speed over time, the residual over the tail-beat phase, its
   spectrum at harmonics of the beat frequency, a whiteness test, turning radius and
   heading-rate errors for turns, parameters stuck at bounds.
2. Which effect is missing: every effect of the library is scored at the fit (a
   Lagrange-multiplier test with CasADi's derivatives at the effect's parameters = 0,
   see ranking.py) and the most promising are refitted with their parameters freed:
   error before and after, the parameters with 95% intervals, Delta AIC.

Writes DIR/diagnosis.json, DIR/diagnosis.html (one self-contained page that says in
words what it sees) and the PNG plots.
"""

from __future__ import annotations

import sys

from werofi_cg.cli.common import Parser, add_effects_option, add_step_options, check_step_options, select_model
from werofi_cg.errors import UsageError
from werofi_cg.outputs import check_folder, claim

# Known before the run; the failure_*.png figures are checked when they are published.
DIAGNOSIS_FILES = ("diagnosis.json", "diagnosis.html")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.common.run`)."""
    ap = Parser(
        prog="python -m werofi_cg.diagnose",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=__doc__.split("\n\n", 1)[1],
    )
    ap.add_argument("dataset", nargs="?", help="data set folder or dataset.toml (default: the bundled demo)")
    ap.add_argument("--fit", metavar="FIT.json", help="use these parameters instead of fitting first")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    ap.add_argument("--top", type=int, default=3, metavar="N", help="refit the N best candidates (default 3)")
    add_step_options(ap)
    ap.add_argument(
        "--force", action="store_true", help="replace the outputs of an earlier diagnose run in DIR (only those)"
    )
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    add_effects_option(ap)
    args = ap.parse_args(argv)
    if args.top < 0:
        raise UsageError("--top must be >= 0")
    check_step_options(args)
    if args.fit is not None and not args.fit.strip():
        raise UsageError("--fit '': empty path; name a fit.json")
    out = check_folder(args.out)
    # The heavy imports (casadi, the compiled model) after the cheap checks and inside run().
    from werofi_cg.diagnose.refits import diagnose
    from werofi_cg.identify.fit import FitError
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import DEMO
    from werofi_cg.report.diagnosis_report import write_outputs
    from werofi_cg.report.fit_report import load_fit
    from werofi_cg.report.sentences import diagnosis_sentences

    provenance = select_model(args.effects, quiet=args.quiet)  # the library's effects, then those of --effects DIR
    dataset = load_dataset(args.dataset if args.dataset else DEMO)
    params = load_fit(args.fit) if args.fit else None
    with claim(out, "diagnose", args.force, DIAGNOSIS_FILES) as claimed:
        for warning in dataset.warnings:  # once every check has passed: a refusal stays one line
            print(f"diagnose: warning: {warning}", file=sys.stderr)
        try:
            record, base, records = diagnose(
                dataset, params, top=args.top, verbose=not args.quiet, step=args.step, step_tol=args.tol
            )
        except FitError as exc:
            sys.stderr.write(f"diagnose: error: {exc}\n")
            return 1
        write_outputs(claimed.staging, record, records, base, provenance)
        claimed.publish()
    for line in diagnosis_sentences(record):
        print(line)
    print(f"\nwrote {out}/diagnosis.json and {out}/diagnosis.html")
    return 0
