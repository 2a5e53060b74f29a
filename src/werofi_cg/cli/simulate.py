"""``python -m werofi_cg.simulate``: simulate one swim and write its track as CSV.

Columns: t, x, y, speed (the marker: position [m] and resultant speed [m/s]),
then q = X, Y, Theta, Phi. Prints the steady speed U (MODEL.md Sec. 5), the
swimming number Sw = U/(f L) and, for a turn, the turning radius.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from werofi_cg.cli.common import Parser, parse_sets
from werofi_cg.errors import UsageError
from werofi_cg.outputs import check_file, note_published, write_atomic

if TYPE_CHECKING:
    from werofi_cg.model.simulation import Swim

HEADER = "t,x,y,speed,X,Y,Theta,Phi"


def swim_csv(swim: Swim) -> str:
    buf = io.StringIO()
    cols = np.column_stack([swim.t, swim.x, swim.y, swim.speed, swim.q])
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
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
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
    ap.add_argument("--step", type=float, default=1 / 300, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--heading0", type=float, default=0.0, metavar="RAD", help="initial heading Theta")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set any model parameter, repeatable (e.g. --set c_d0=2.0 --set c_s=0.01)",
    )
    ap.add_argument("--out", metavar="FILE.csv", help="write the track here (t,x,y,speed,X,Y,Theta,Phi)")
    ap.add_argument(
        "--force",
        action="store_true",
        help="replace an existing FILE.csv written by simulate (never a CSV of a data set)",
    )
    args = ap.parse_args(argv)
    sets = parse_sets(args.set)
    for name in ("frequency", "amplitude", "bias", "heading0"):
        if name in sets:
            raise UsageError(f"--set {name}: use --{name}")
    if args.out is not None:  # "" too: it must be refused, not mean "no output"
        check_file(args.out, args.force, "--out", header=HEADER)
    from werofi_cg.model.simulation import simulate  # loads the compiled model: after the cheap checks

    swim = simulate(
        frequency=args.frequency,
        amplitude=args.amplitude,
        bias=args.bias,
        duration=args.duration,
        rate=args.rate,
        step=args.step,
        heading0=args.heading0,
        **sets,
    )
    if args.out is not None:
        write_atomic(args.out, swim_csv(swim))
        note_published(args.out)
    print(summary(swim))
    return 0
