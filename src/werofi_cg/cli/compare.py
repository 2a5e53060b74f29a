"""``python -m werofi_cg.compare``: the paper's comparison (Sec. V, Fig. 10-12) in the model, for any designs.

Default: WE-Rofi against the RobotShark-like serial fish (fishes/robotshark.toml), both at
the same tail-tip amplitude, 1-4 Hz. Writes into --out: compare.csv (one row per design and
frequency), servo_power.png (like Fig. 10), speed_cot.png (like Fig. 12), verdicts.md (each
of the paper's three claims: holds or does not hold in the model, mechanically and with the
servo-loss model) and compare.json (the settings and designs); prints the table and the
verdicts. Every option and fish file is checked, and every amplitude matched, before the
first gait runs.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from pathlib import Path

from werofi_cg.cli.common import Parser
from werofi_cg.errors import UsageError
from werofi_cg.model import ranges
from werofi_cg.model.servo_loss import NAMES, TYPICAL
from werofi_cg.outputs import check_folder, claim

FILES = ("compare.csv", "compare.json", "verdicts.md", "servo_power.png", "speed_cot.png")
DEFAULT_FISHES = ("werofi", "robotshark")


def _parser() -> Parser:
    ap = Parser(prog="python -m werofi_cg.compare", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--fish",
        action="append",
        default=[],
        metavar="FILE",
        help="a fish description file (docs/fishes.md) or a shipped fish (werofi, robotshark); repeatable, the "
        "first plays WE-Rofi's part in the verdicts (default: werofi, then robotshark)",
    )
    ap.add_argument("--frequency", default="1:4:4", metavar="AXIS", help="Hz, start:stop:n or a comma list (1:4:4)")
    ap.add_argument(
        "--amplitude", type=float, default=0.085, metavar="M", help="tail-tip amplitude in m, every design (0.085)"
    )
    ap.add_argument(
        "--reference-frequency",
        type=float,
        default=1.0,
        metavar="HZ",
        help="where the amplitudes are matched (default 1 Hz, the paper's Fig. 10)",
    )
    ap.add_argument(
        "--servo-loss",
        default=",".join(f"{k}={v:g}" for k, v in TYPICAL.items()),
        metavar="K=V,...",
        help="the servo-loss model for the electrical power, every servo: P0 [W], c_cu [W/(N m)^2], eta, regen "
        "(default the hobby servo's: %(default)s)",
    )
    ap.add_argument("--step", type=float, default=1 / 300, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--max-duration", type=float, default=300.0, metavar="S", help="per gait (default 300)")
    ap.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores; 1: serial)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, or local:N for a LocalCluster")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder")
    ap.add_argument(
        "--resume", action="store_true", help="reuse the gaits an interrupted run with these settings finished"
    )
    ap.add_argument("--force", action="store_true", help="replace an earlier comparison's files in DIR")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return ap


def _loss(text: str) -> dict[str, float]:
    """The loss parameters of --servo-loss, one value each for every servo (unset: the hobby servo's)."""
    from werofi_cg.keyvalues import key_values

    where = f"--servo-loss {text!r}"
    given = key_values(text, where, lambda k: k in NAMES, ", ".join(NAMES))
    values = dict(TYPICAL)
    for key, value in given.items():
        try:
            v = float(value)
        except ValueError:
            raise UsageError(f"{where}: {key} must be a number, got {value!r}") from None
        if not math.isfinite(v):
            raise UsageError(f"{where}: {key} must be finite, got {value!r}")
        values[key] = v
    if not 0 < values["eta"] <= 1:
        raise UsageError(f"{where}: eta must be in (0, 1] (an efficiency), got {values['eta']:g}")
    if values["c_cu"] < 0 or values["P0"] < 0:
        raise UsageError(f"{where}: P0 and c_cu must be >= 0, got {values['P0']:g} and {values['c_cu']:g}")
    return values


def _settings(args: object) -> object:
    from werofi_cg.compare.run import Settings
    from werofi_cg.sweep.grid import check_axis, parse_axis

    frequencies = parse_axis(args.frequency, "--frequency")
    warnings = check_axis("frequency", frequencies, "--frequency")
    warnings += check_axis("amplitude", (args.amplitude,), "--amplitude")
    warnings += [w for w in [ranges.check("frequency", args.reference_frequency, "--reference-frequency")] if w]
    for option, value in (("--step", args.step), ("--max-duration", args.max_duration)):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{option} must be a positive number, got {value!r}")
    if args.step > 1 / max(frequencies) / 20:
        raise UsageError(
            f"--step {args.step:g}: at least 20 steps per tail beat are needed (<= {0.05 / max(frequencies):g} s)"
        )
    ranges.check_steps(args.max_duration, args.step, "--max-duration")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected at least 1")
    loss = _loss(args.servo_loss)
    settings = Settings(
        frequencies, args.amplitude, args.reference_frequency, tuple(loss.items()), args.step, args.max_duration
    )
    return settings, warnings


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.common.run`)."""
    args = _parser().parse_args(argv)
    settings, warnings = _settings(args)
    out = check_folder(args.out)
    fishes = args.fish or list(DEFAULT_FISHES)
    if len(fishes) < 2:
        raise UsageError("--fish: a comparison needs at least two designs (give --fish twice or more)")
    from werofi_cg.compare import figures, run, table, verdicts
    from werofi_cg.model.fishes import fish_file
    from werofi_cg.sweep.executor import make_executor

    files = [fish_file(f) for f in fishes]  # a missing file is refused here, before any derivation
    plan = run.prepare([str(f) for f in files], settings, quiet=args.quiet)
    for w in warnings:
        print(f"warning: {w}")
    with claim(out, "compare", args.force, FILES) as claimed:
        executor = make_executor(args.scheduler, args.workers)
        try:
            results = run.run(plan.jobs + plan.explain, executor, args.resume, io.StringIO() if args.quiet else None)
        finally:
            executor.close()
        main_results = [results[j] for j in plan.jobs]
        explain = {0: results[plan.explain[0]]} if plan.explain else {}
        text = table.text_table(plan.designs, main_results)
        lowest = min(settings.frequencies)
        verdict = verdicts.verdicts(plan.designs, main_results, dict(settings.loss), explain)
        staging = claimed.staging
        (staging / "compare.csv").write_text(table.csv_text(plan.designs, main_results), encoding="utf-8")
        (staging / "verdicts.md").write_text(verdict + "\n", encoding="utf-8")
        figures.servo_power_figure(
            plan.designs, [r for r in main_results if r.job.frequency == lowest], staging / "servo_power.png"
        )
        figures.speed_cot_figure(plan.designs, main_results, staging / "speed_cot.png")
        record = _record(plan, settings, files)
        (staging / "compare.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        claimed.publish()
    print(text)
    print(verdict)
    print(f"wrote {out}/: {', '.join(FILES)}")
    return 0


def _record(plan: object, settings: object, files: list[Path]) -> dict[str, object]:
    """compare.json: what the comparison was made from and at."""
    from werofi_cg.model.build import manifest

    designs = []
    for d, folder, mt, f in zip(plan.designs, plan.folders, plan.matched, files):
        designs.append(
            {
                "name": d.name,
                "fish_file": str(f),
                "fish_sha256": hashlib.sha256(f.read_bytes()).hexdigest(),
                "model_c_sha256": manifest(Path(folder)).get("c_sha256"),
                "amplitude": {
                    "target_m": mt.amplitude,
                    "reached_m": mt.tip,
                    "scale": mt.scale,
                    "value": mt.value,
                    "command_m": mt.command,
                    "reference_frequency_hz": mt.reference_frequency,
                },
                "servos": list(d.servos),
                "body_length_m": d.body_length,
            }
        )
    return {
        "format": 1,
        "frequencies_hz": list(settings.frequencies),
        "amplitude_m": settings.amplitude,
        "servo_loss": dict(settings.loss),
        "step_s": settings.step,
        "max_duration_s": settings.max_duration,
        "designs": designs,
    }
