"""``python -m werofi_cg.synth``: write a synthetic data set (DATA.md format) from the model."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from werofi_cg.cli.common import Parser, add_effects_option, parse_sets, select_model
from werofi_cg.errors import UsageError
from werofi_cg.measurements.points import parse_point_option
from werofi_cg.measurements.synth import (
    DEFAULT_DURATION,
    DEFAULT_NOISE,
    DEFAULT_RATE,
    DEFAULT_STEP,
    PRESETS,
    TRUTH,
    make_dataset,
    parse_spec,
)
from werofi_cg.model.servo_loss import parse_loss

EPILOG = """\
Each run starts at rest at the origin (CPG at zero, Phi at its rest angle) with the
given heading. The CSVs hold t, x, y of the marker with iid Gaussian noise (--noise);
dataset.toml holds only DATA.md keys; synth.json holds the truth (every parameter, noise,
seed, specs, command line).

--preset paper: nine straight identification runs f1.00 ... f3.00 (f = 1, 1.25, ..., 3 Hz,
a = 0.085 m) at headings k * 40 degrees (k = 0..8), so that a pool current is met from
nine directions, plus the validation runs turn (2 Hz, b = 0.47 rad) and f5.00a9
(5 Hz, a = 0.09 m). --experiment runs are added after the preset when both are given.

The bundled demo (src/werofi_cg/data/demo) hides a water current the paper's model lacks:
  python -m werofi_cg.synth --preset paper --out src/werofi_cg/data/demo --name werofi-demo
    --noise 0.001 --seed 1 --set c_m=0.2 --set c_f0=0.02 --set c_f12=0.5 --set c_f3=0.6
    --set c_d0=2.0 --set c_d12=6.0 --set c_d3=1.0 --set K_s=1.5 --set u_cx=0.02
    --set u_cy=-0.015
"""


SERVO_LOSS_HELP = (
    "also write servo powers P1, P2 drawn by this loss model (model/servo_loss.py), comma-separated key=value: "
    "P0 (W), c_cu (W/(N m)^2), eta (0-1], regen (share of back-driven power returned), for both servos or with "
    "_1/_2 for one, and noise (W, iid Gaussian); unset keys P0=0.5,c_cu=2,eta=0.6,regen=0,noise=0. "
    "E.g. P0=0.5,c_cu=2.0,eta=0.6,noise=0.02"
)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keep the epilog's layout (the demo command); wrap the option help."""


def build_parser() -> Parser:
    """The command line of ``python -m werofi_cg.synth``.

    Over 60 lines: one statement per option, in the order --help lists them.
    """
    ap = Parser(
        prog="python -m werofi_cg.synth",
        epilog=EPILOG,
        formatter_class=_Formatter,
        description="Write a synthetic data set (DATA.md format) from the model.",
    )
    ap.add_argument("--out", required=True, metavar="DIR", help="data set folder to write (its parent must exist)")
    ap.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="a predefined set of runs (default: paper, when no --experiment is given)",
    )
    ap.add_argument(
        "--experiment",
        action="append",
        default=[],
        metavar="SPEC",
        help="a run as comma-separated key=value: name, f (Hz, required), a (m, default 0.085), "
        "b (rad, default 0), heading (rad, default 0), role (identify|validate, default "
        "identify), duration (s, default --duration); repeatable. E.g. "
        "name=turn,f=2,b=0.47,role=validate",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any model or effect parameter, repeatable (e.g. --set u_cx=0.02 --set c_d0=2.0)",
    )
    ap.add_argument(
        "--noise",
        type=float,
        default=DEFAULT_NOISE,
        metavar="M",
        help=f"std of the Gaussian noise on x and y in metres (default {DEFAULT_NOISE:g})",
    )
    ap.add_argument("--seed", type=int, default=0, metavar="N", help="noise seed (default 0)")
    ap.add_argument(
        "--rate", type=float, default=DEFAULT_RATE, metavar="HZ", help=f"output sample rate (default {DEFAULT_RATE:g})"
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION,
        metavar="S",
        help=f"simulated time per run (default {DEFAULT_DURATION:g})",
    )
    ap.add_argument("--step", type=float, default=DEFAULT_STEP, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--speed-column", action="store_true", help="also write the model's exact marker speed")
    ap.add_argument("--reels", action="store_true", help="also write the model's reel angles A1, A2")
    ap.add_argument("--servo-loss", metavar="SPEC", help=SERVO_LOSS_HELP)
    ap.add_argument(
        "--point",
        action="append",
        default=[],
        metavar="NAME=LINK:X,Y",
        help="also track a body point rigid on link 0 (head) or 3 (fin) at X,Y in that link's frame [m], written as "
        "columns NAME_x, NAME_y and a [points] entry; repeatable. E.g. --point tail_tip=3:0.1355,0",
    )
    ap.add_argument("--point-noise", type=float, metavar="M", help="std of the points' noise [m] (default --noise)")
    ap.add_argument("--name", help="data set name (default: the folder's name)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing data set in DIR")
    add_effects_option(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.run`)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    if not args.out.strip():
        raise UsageError("--out '': empty path; name the data set folder to write")
    if args.seed < 0:
        raise UsageError(f"--seed must be a non-negative integer, got {args.seed}")
    # No --preset means the paper's set, unless the runs are given one by one.
    preset = args.preset or (None if args.experiment else "paper")
    runs = PRESETS[preset]() if preset else []
    runs += [parse_spec(text) for text in args.experiment]
    points = tuple(parse_point_option(text) for text in args.point)
    if len({p.name for p in points}) < len(points):
        raise UsageError("--point: a point name given twice")
    loss, power_noise = parse_loss(args.servo_loss) if args.servo_loss is not None else (None, 0.0)
    select_model(args.effects)  # derives and compiles a model with --effects on first use
    out = make_dataset(
        Path(args.out),
        runs,
        parse_sets(args.set, "--set"),
        noise=args.noise,
        seed=args.seed,
        rate=args.rate,
        duration=args.duration,
        step=args.step,
        speed_column=args.speed_column,
        reels=args.reels,
        force=args.force,
        name=args.name,
        servo_loss=loss,
        power_noise=power_noise,
        points=points,
        point_noise=args.point_noise,
        # --force does not change the set; leaving it out keeps a rerun byte-identical.
        command=shlex.join(["python", "-m", "werofi_cg.synth", *(a for a in argv if a != "--force")]),
    )
    n_id = sum(s.role == "identify" for s in runs)
    print(
        f"wrote {out}: {len(runs)} experiments ({n_id} identify, {len(runs) - n_id} validate); truth in {out / TRUTH}"
    )
    return 0
