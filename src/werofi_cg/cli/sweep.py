"""``python -m werofi_cg.sweep``: steady speed and swimming number over a grid of gaits (Fig. 7, Fig. 8).

Writes into --out: rows.csv (one row per gait: i, f, a, b, U, settled, Sw,
turning_radius, P1, P2, PTP1, PTP2, COT, duration, change; appended as gaits arrive),
sweep.json (the settings, for --resume), speed_map.png (Fig. 7), swimming_number.png
(Fig. 8) and table.md. Every option is checked, the data set read and the scheduler
connected before the first gait runs.
"""

from __future__ import annotations

import sys
from pathlib import Path

from werofi_cg.cli.common import Parser, add_effects_option, parse_sets, select_model
from werofi_cg.errors import UsageError
from werofi_cg.model import ranges
from werofi_cg.outputs import note_published, write_atomic
from werofi_cg.sweep import grid as grid_mod
from werofi_cg.sweep.rows import ROWS_FILE

FIGURES = ("speed_map.png", "swimming_number.png", "table.md")


def _parser() -> Parser:
    ap = Parser(prog="python -m werofi_cg.sweep", description=__doc__.split("\n\n")[0])
    axis = "start:stop:n or a comma list"
    ap.add_argument("--frequency", default=grid_mod.DEFAULT_FREQUENCY, metavar="AXIS", help=f"Hz, {axis} (1:5:9)")
    ap.add_argument(
        "--amplitude", default=grid_mod.DEFAULT_AMPLITUDE, metavar="AXIS", help=f"tail-tip amplitude in m, {axis}"
    )
    ap.add_argument("--bias", default=grid_mod.DEFAULT_BIAS, metavar="AXIS", help=f"CPG offset in rad, {axis} (0)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="any model parameter")
    ap.add_argument("--fit", metavar="FIT.json", help="an identified fish: the parameters of identify's fit.json")
    ap.add_argument("--data", metavar="DATASET", help="overlay each experiment's measured steady speed")
    ap.add_argument("--max-duration", type=float, default=300.0, metavar="S", help="per gait (default 300)")
    ap.add_argument("--duration", type=float, metavar="S", help="a fixed duration instead of settling")
    ap.add_argument("--step", type=float, default=1 / 300, metavar="S", help="RK4 step (default 1/300)")
    ap.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores; 1: serial)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, or local:N for a LocalCluster")
    ap.add_argument("--task-seconds", type=float, default=1.0, metavar="S", help="compiled work per task")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted sweep in DIR")
    ap.add_argument("--force", action="store_true", help="start over, replacing an earlier sweep's files in DIR")
    add_effects_option(ap)
    return ap


def _params(args: object, model: object) -> dict[str, float]:
    """The fit's parameters, then --set; names and values checked, the gait's own parameters refused."""
    from werofi_cg.report.fit_report import read_fit

    values: dict[str, float] = {}
    if args.fit:
        for section, table in read_fit(Path(args.fit)).items():
            for name, value in table.items():
                if name not in model.param_info:
                    raise UsageError(f"--fit {args.fit}: {section}.{name}: the model has no such parameter")
                values[name] = value
    sets = parse_sets(args.set)
    for name in sets:
        if name in grid_mod.GAIT_PARAMETERS or name in ("frequency", "amplitude", "bias"):
            raise UsageError(f"--set {name}: set by the grid; use --{grid_mod.GAIT_PARAMETERS.get(name, name)}")
    values |= sets
    for name in [n for n in values if n in grid_mod.GAIT_PARAMETERS]:
        values.pop(name)  # a fit records the CPG it was fitted with; the grid sets its own
    model.params(**values)  # unknown names and values below their minimum: one line
    for name, value in values.items():
        ranges.check_cpg(name, value, f"--set {name}")
    return values


def _check_times(args: object) -> None:
    for option, value in (("--max-duration", args.max_duration), ("--duration", args.duration), ("--step", args.step)):
        if value is not None and not value > 0:
            raise UsageError(f"{option} must be a positive number, got {value:g}")
    total = args.duration if args.duration is not None else args.max_duration
    option = "--duration" if args.duration is not None else "--max-duration"
    ranges.check("duration", total, option)  # refuse outside 0-3600 s; a sweep's gaits run long, so no warning
    ranges.check_steps(total, args.step, option)
    if args.task_seconds <= 0:
        raise UsageError(f"--task-seconds must be positive, got {args.task_seconds:g}")


def _check_out(args: object) -> Path:
    from werofi_cg.sweep.run import check_folder_for  # ownership and format of an earlier sweep's files

    return check_folder_for(args.out, args.resume, args.force)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.resume and args.force:
        raise UsageError("--resume and --force exclude each other: continue the sweep, or start over")
    grid, warnings = grid_mod.make_grid(args.frequency, args.amplitude, args.bias)
    _check_times(args)
    out = _check_out(args)
    select_model(args.effects)  # derives and compiles a model with --effects on first use
    from werofi_cg.model.compiled import compiled  # loads the library: after the cheap checks
    from werofi_cg.sweep.gait import GaitSettings

    model = compiled()
    params = _params(args, model)
    measured = []
    if args.data:
        from werofi_cg.sweep.measured import measured_points

        measured = measured_points(args.data, model.body_length)
    settings = GaitSettings(
        tuple(sorted(params.items())),
        args.step,
        args.max_duration,
        args.duration,
        model.manifest.get("c_sha256"),
        str(model.generated) if args.effects else None,
    )
    for w in warnings:
        sys.stderr.write(f"sweep: warning: {w}\n")
    return _execute(args, grid, settings, out, measured)


def _execute(args: object, grid: object, settings: object, out: Path, measured: list) -> int:
    from werofi_cg.report.sweep_figures import markdown_table, speed_map, swimming_number
    from werofi_cg.sweep.executor import make_executor
    from werofi_cg.sweep.run import hold_folder, run_sweep

    executor = make_executor(args.scheduler, args.workers)  # connects: an unreachable scheduler fails here
    try:
        with hold_folder(out, args.resume, args.force):
            sys.stderr.write(f"sweep: {len(grid)} gaits on {executor.name} ({executor.workers} workers)\n")
            note_published(out / ROWS_FILE)  # rows arrive from the first task on: an interrupt names the file
            rows = run_sweep(grid, settings, executor, out, args.resume, args.task_seconds)
            ordered = [rows[i] for i in sorted(rows)]
            written = [out / ROWS_FILE, out / "sweep.json"]
            written.append(speed_map(ordered, measured, out / FIGURES[0]))
            written.append(swimming_number(ordered, measured, out / FIGURES[1]))
            write_atomic(out / FIGURES[2], markdown_table(ordered))
            written.append(out / FIGURES[2])
    finally:
        executor.close()
    unsettled = sum(not r.settled for r in ordered)
    print(f"{len(ordered)} gaits, {unsettled} not settled; wrote " + ", ".join(str(p) for p in written))
    return 0
