"""``python -m werofi_cg.simulate``: simulate one swim and write its track as CSV.

Columns: t, x, y, speed (the marker: position [m] and resultant speed [m/s]),
then q = X, Y, Theta, Phi, then the servos: reel torques tau1, tau2 [N m], mechanical
powers P1, P2 [W] and reel angles A1, A2 [rad]. Prints the steady speed U (MODEL.md
Sec. 5), the swimming number Sw = U/(f L), for a turn the turning radius, and per servo
the mean and peak-to-peak power and mean |tau| over the last whole tail beat, with the
cost of transport COT = (P1 + P2) / U (MODEL.md Sec. 6; mechanical power at the reels).
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from werofi_cg.cli.common import (
    Parser,
    add_effects_option,
    add_step_options,
    check_step_options,
    parse_sets,
    select_model,
)
from werofi_cg.errors import UsageError
from werofi_cg.outputs import claim_file, publish_file, publishing

if TYPE_CHECKING:
    from werofi_cg.model.simulation import Swim

HEADER = "t,x,y,speed,X,Y,Theta,Phi,tau1,tau2,P1,P2,A1,A2"


def swim_csv(swim: Swim) -> str:
    buf = io.StringIO()
    servo = swim.servo_track()
    cols = np.column_stack([swim.t, swim.x, swim.y, swim.speed, swim.q, servo["tau"], servo["P"], servo["A"]])
    np.savetxt(buf, cols, delimiter=",", header=HEADER, comments="", fmt="%.9g")
    return buf.getvalue()


def summary(swim: Swim) -> str:
    s = swim.steady
    lines = [
        f"steady speed U = {s.U:.5f} m/s"
        + (
            ""
            if s.settled
            else f"  (NOT settled: last two cycle means differ by {100 * s.change:.2f}%; increase --duration)"
        ),
        f"swimming number Sw = U/(f L) = {swim.swimming_number:.4f}",
    ]
    if swim.turning_radius is not None:
        lines.append(f"turning radius = {swim.turning_radius:.3f} m")
    m = swim.servo
    for i in range(2):
        lines.append(
            f"servo {i + 1}: mean power {m.mean_power[i]:.4g} W, PTP {m.ptp_power[i]:.4g} W, "
            f"mean |tau| {m.mean_abs_tau[i]:.4g} N m"
        )
    lines.append(
        f"COT = {m.cot:.4g} J/m ((P1 + P2) = {m.total_power:.4g} W over U = {m.U:.5f} m/s; "
        "mechanical power at the reels)"
    )
    how = {"table": "from the gait table", "measured": "measured by step doubling", "fixed": "fixed by --step"}
    lines.append(f"RK4 step {swim.step:.4g} s (1/{1 / swim.step:.0f} s), {how.get(swim.step_source, swim.step_source)}")
    lines += [f"warning: {w}" for w in swim.warnings]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Over 60 lines: one argparse call per option, then the checks before any work."""
    ap = Parser(
        prog="python -m werofi_cg.simulate",
        description=__doc__.split("\n\n")[0],
        epilog="Defaults: the paper's Table III parameters, 2 Hz, 8.5 cm, straight. "
        "Parameter names: see generated/manifest.json (e.g. c_m, c_d0, K_s, c_s, u_cx).",
    )
    ap.add_argument("--frequency", type=float, default=2.0, metavar="HZ", help="swing frequency f (default 2)")
    ap.add_argument(
        "--amplitude", type=float, default=0.085, metavar="M", help="tail-tip amplitude a in metres (default 0.085)"
    )
    ap.add_argument("--bias", type=float, default=0.0, metavar="RAD", help="CPG offset b1 = b2 (default 0)")
    ap.add_argument("--duration", type=float, default=40.0, metavar="S", help="simulated time (default 40)")
    ap.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="output sample rate (default 50)")
    add_step_options(ap)
    ap.add_argument("--heading0", type=float, default=0.0, metavar="RAD", help="initial heading Theta")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set any model parameter, repeatable (e.g. --set c_d0=2.0 --set c_s=0.01)",
    )
    ap.add_argument("--out", metavar="FILE.csv", help=f"write the track here ({HEADER})")
    ap.add_argument(
        "--servo-figure",
        metavar="FILE.png",
        help="plot the reel angles and both servos' power over two steady cycles (the paper's Fig. 10)",
    )
    add_effects_option(ap)
    ap.add_argument(
        "--force",
        action="store_true",
        help="replace an existing FILE.csv written by simulate (never a CSV of a data set)",
    )
    args = ap.parse_args(argv)
    check_step_options(args)
    sets = parse_sets(args.set)
    for name in ("frequency", "amplitude", "bias", "heading0"):
        if name in sets:
            raise UsageError(f"--set {name}: use --{name}")
    if args.out is not None:  # "" too: it must be refused, not mean "no output"
        claim_file(args.out, "simulate", args.force, "--out")  # held until published: one run per file
    if args.servo_figure is not None:
        claim_file(args.servo_figure, "simulate", args.force, "--servo-figure")
    select_model(args.effects)  # derives and compiles a model with --effects on first use
    from werofi_cg.model.simulation import simulate  # loads the compiled model: after the cheap checks

    swim = simulate(
        frequency=args.frequency,
        amplitude=args.amplitude,
        bias=args.bias,
        duration=args.duration,
        rate=args.rate,
        step=args.step,
        tol=args.tol,
        heading0=args.heading0,
        **sets,
    )
    if args.out is not None:
        publish_file(args.out, swim_csv(swim))
    if args.servo_figure is not None:
        from werofi_cg.report.servo_figure import servo_figure

        with publishing(args.servo_figure) as tmp:
            servo_figure(swim.servo, tmp, f"{args.frequency:g} Hz, {100 * args.amplitude:g} cm")
    print(summary(swim))
    return 0
