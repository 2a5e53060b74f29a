"""``python -m werofi_cg.design DATASET --out DIR``: the next runs that would tell each candidate effect apart.

Each candidate effect's speed signature at its typical value is split, by the sensitivities at the
fit, into what a re-tuning of the baseline on the measured and suggested runs together can mimic and
what it cannot. Runs are added one at a time (greedy T-optimal design), each the gait of a grid over
MODEL.md Sec. 9's operating range and the servo limits that most raises the candidates' noncentrality
of that unmimicable part. For each run it predicts the probability that the refit's Delta AIC test
confirms each candidate, and the 95% interval half-width it would reach.

A baseline coefficient the data leave open (``--candidates c_f3``: its profile interval is its bound
range) gets a D_s-optimal design instead: each run added is the gait that most narrows the
coefficients' predicted 95% intervals, every other baseline parameter refitted alongside.

Writes DIR/design.json (``runs`` in the order to do them, DATA.md keys, predictions per candidate, a
``python -m werofi_cg.synth --experiment`` value) and DIR/design.png (predicted detection against the
number of runs added; for coefficients, their half-width). Candidates default to the effects this
data cannot tell from a re-tuning. Planned runs are assumed at the data set's rate, marker and
position noise. Servo power is mechanical power at the reel, a lower bound of the electrical power
the limit is about.
"""

from __future__ import annotations

import json
import math
import sys

from werofi_cg.cli.common import Parser, add_effects_option, add_step_options, check_step_options, select_model
from werofi_cg.errors import UsageError
from werofi_cg.model import ranges
from werofi_cg.outputs import check_folder, claim

DESIGN_FILES = ("design.json", "design.png")
MAX_BUDGET = 20
MIN_DURATION = 4.0  # s: the estimator and the servo's last whole cycle need a few tail beats at 1 Hz


def _parser() -> Parser:
    ap = Parser(
        prog="python -m werofi_cg.design",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
        epilog=__doc__.split("\n\n", 2)[2],
    )
    ap.add_argument("dataset", nargs="?", help="data set folder or dataset.toml (default: the bundled demo)")
    ap.add_argument("--fit", metavar="FIT.json", help="use these baseline parameters instead of fitting first")
    ap.add_argument(
        "--candidates",
        metavar="LIST",
        help="effects or their parameters, comma-separated, e.g. c_n,c_s; or baseline coefficients the data "
        "leave open (e.g. c_f3): then the runs that would most narrow their intervals",
    )
    ap.add_argument("--budget", type=int, default=3, metavar="N", help="runs to suggest (default 3)")
    ap.add_argument("--duration", type=float, default=30.0, metavar="S", help="duration of each run (default 30)")
    ap.add_argument("--max-torque", type=float, default=1.0, metavar="NM", help="peak torque per servo (1.0 N m)")
    ap.add_argument("--max-power", type=float, default=12.0, metavar="W", help="peak power per servo (12 W)")
    add_step_options(ap)
    add_effects_option(ap)
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    ap.add_argument("--force", action="store_true", help="replace the outputs of an earlier design run in DIR")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def _positive(option: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{option} must be a positive number, got {value!r}")
    return value


def _check(args: object) -> list[str] | None:
    """The cheap checks, before any work; the candidate names as a list (None: the default)."""
    if not 1 <= args.budget <= MAX_BUDGET:
        raise UsageError(f"--budget must be between 1 and {MAX_BUDGET}, got {args.budget}")
    _positive("--duration", args.duration)
    warning = ranges.check("duration", args.duration, "--duration")
    if warning and not args.quiet:
        sys.stderr.write(f"design: warning: {warning}\n")
    if args.duration < MIN_DURATION:
        raise UsageError(f"--duration {args.duration:g} s is too short; at least {MIN_DURATION:g} s")
    for option in ("--max-torque", "--max-power"):
        _positive(option, getattr(args, option[2:].replace("-", "_")))
    if args.fit is not None and not args.fit.strip():
        raise UsageError("--fit '': empty path; name a fit.json")
    if args.candidates is None:
        return None
    names = [n.strip() for n in args.candidates.split(",")]
    if not all(names):
        raise UsageError(f"--candidates {args.candidates!r}: expected names separated by commas, e.g. c_n,c_s")
    return names


def _check_candidates(names: list[str] | None) -> None:
    from werofi_cg.identify.fit import BASELINE
    from werofi_cg.model.compiled import compiled

    model = compiled()
    known = set(model.effects) | {p for ps in model.effects.values() for p in ps}
    for n in names or []:
        if n not in known and n not in BASELINE:
            raise UsageError(
                f"--candidates {n}: no effect has that name or parameter, and it is not one of the "
                f"eight baseline coefficients; known: {', '.join(sorted(known) + list(BASELINE))}"
            )
    from werofi_cg.design.plan import asked_coefficients

    asked_coefficients(names, list(BASELINE))  # refuses effects and coefficients mixed, before any work


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.common.run`)."""
    args = _parser().parse_args(argv)
    check_step_options(args)
    names = _check(args)
    out = check_folder(args.out)
    model_record = select_model(args.effects, quiet=args.quiet)
    _check_candidates(names)
    from werofi_cg.design.gaits import ServoLimits
    from werofi_cg.design.plan import design
    from werofi_cg.design.record import to_json
    from werofi_cg.identify.fit import FitError
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import DEMO
    from werofi_cg.report.design_figure import design_figure
    from werofi_cg.report.fit_report import load_fit

    dataset = load_dataset(args.dataset if args.dataset else DEMO)
    params = load_fit(args.fit) if args.fit else None
    limits = ServoLimits(args.max_torque, args.max_power)
    with claim(out, "design", args.force, DESIGN_FILES) as claimed:
        try:
            d = design(
                dataset,
                params,
                names,
                args.budget,
                args.duration,
                limits,
                step=args.step,
                tol=args.tol,
                verbose=not args.quiet,
            )
        except FitError as exc:
            return _fail(str(exc))
        record = to_json(d, {"dataset": str(dataset.root), "model": model_record})
        (claimed.staging / "design.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        design_figure(record, claimed.staging / "design.png")
        claimed.publish()
    for line in summary(record):
        print(line)
    print(f"\nwrote {out}/design.json and {out}/design.png")
    return 0


def _fail(message: str) -> int:
    sys.stderr.write(f"design: error: {message}\n")
    return 1


def summary(record: dict) -> list[str]:
    """The suggested runs and what each candidate would reach, one line each."""
    lines = []
    coefficients = record.get("kind") == "coefficients"
    for name in record["candidates"]:
        p = record["now"][name]
        now = f"+-{p['half_width'][name]:.3g}" if coefficients else f"detection {p['detection_probability']:.2f}"
        lines.append(f"{name}: now {now} (predicted)")
    for k, r in enumerate(record["runs"], start=1):
        preds = ", ".join(
            (f"{e} " if coefficients else f"{e} {p['detection_probability']:.2f} ")
            + f"(+-{'/'.join(f'{v:.3g}' for v in p['half_width'].values())})"
            for e, p in r["predictions"].items()
        )
        lines.append(
            f"run {k}: f = {r['frequency_hz']:g} Hz, a = {r['amplitude_m']:g} m, b = {r['bias_rad']:g} rad, "
            f"heading {r['heading0_rad']:.3g} rad, {r['duration_s']:g} s -> {preds}"
        )
    return lines
