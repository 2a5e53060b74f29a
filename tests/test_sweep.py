"""The sweep (werofi_cg.sweep): axes, the settling rule, rows bit for bit, resume, bad input.

Rows are checked against ``simulate`` of the same length (the chunked integration must
be the same bits as one long C call), against each other across task groupings and
executors (serial and local processes), and across an interrupted-and-resumed sweep
(which must recompute nothing it had written). The Dask executor is in test_sweep_dask.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from werofi_cg import simulate
from werofi_cg.cli.common import run
from werofi_cg.cli.sweep import main
from werofi_cg.errors import UsageError
from werofi_cg.sweep.executor import ProcessExecutor, SerialExecutor, Task, plan_tasks
from werofi_cg.sweep.gait import MIN_CYCLES, SERVO_COLUMNS, GaitSettings, run_gait, settled_cycle
from werofi_cg.sweep.grid import Gait, make_grid, parse_axis
from werofi_cg.sweep.rows import HEADER, RowWriter, format_row, parse_row, read_rows
from werofi_cg.sweep.run import hold_folder, run_sweep

ROOT = Path(__file__).resolve().parents[1]
SHORT = GaitSettings(max_duration=8.0)  # 4-5 Hz gaits settle within it; lower ones do not


def small_grid():
    return make_grid("4:5:3", "0.06,0.09", "0,0.2")[0]


def test_axis_syntax():
    assert parse_axis("1:5:9", "--frequency") == tuple(np.linspace(1, 5, 9))
    assert parse_axis("0.055, 0.07,0.09", "--amplitude") == (0.055, 0.07, 0.09)
    assert parse_axis("2:2:1", "--frequency") == (2.0,)
    for bad in ("", "5:1:3", "1:5:0", "1:5:-2", "1:5", "1:5:2.5", "2,1", "1,,2", "1,nan", "x"):
        with pytest.raises(UsageError):
            parse_axis(bad, "--frequency")


def test_ranges_refuse_and_warn():
    grid, warnings = make_grid("0.5,2", "0.1", "0")
    assert len(grid) == 2 and len(warnings) == 2  # 0.5 Hz and 10 cm: outside operating, inside accepted
    for f, a, b in (("20", "0.08", "0"), ("2", "-0.05", "0"), ("2", "0.08", "2")):
        with pytest.raises(UsageError):
            make_grid(f, a, b)


def _quiet(means, k):
    """The rule written out: every consecutive change over cycles ceil(k/2)..k below 0.1%."""
    return k >= MIN_CYCLES and all(
        abs(means[j] - means[j - 1]) / abs(means[j]) < 1e-3 for j in range(max(1, (k + 1) // 2), k + 1)
    )


def test_settling_rule_needs_the_second_half_quiet():
    ramp = 1 - np.exp(-np.arange(40) / 3.0)
    k = settled_cycle(ramp)
    assert k == next(j for j in range(len(ramp)) if _quiet(ramp, j))
    # The last two cycles alone met the rule long before: at the first quiet pair.
    first_pair = next(j for j in range(1, len(ramp)) if abs(ramp[j] - ramp[j - 1]) / ramp[j] < 1e-3)
    assert first_pair < k
    # A quiet crest of an overshoot alone does not settle: the half before it moved.
    crest = np.concatenate([np.linspace(0.1, 1, 10), [1.0, 1.0005, 1.0]])
    assert settled_cycle(crest) is None


def test_gait_is_bit_identical_to_simulate_of_its_length():
    for gait in (Gait(0, 5.0, 0.09, 0.0), Gait(1, 4.5, 0.07, 0.3)):
        row = run_gait(gait, GaitSettings())
        assert row.settled and row.duration < 60
        swim = simulate(
            frequency=gait.frequency,
            amplitude=gait.amplitude,
            bias=gait.bias,
            duration=row.duration,
            step=GaitSettings().step,  # a sweep keeps its fixed step (README: The step)
        )
        assert row.U == swim.U and row.Sw == swim.swimming_number
        assert all(math.isfinite(getattr(row, c)) for c in SERVO_COLUMNS) and row.COT > 0
        if gait.bias:
            assert row.turning_radius == swim.turning_radius
        else:
            assert row.turning_radius == math.inf


def test_unsettled_gait_is_kept_and_marked():
    row = run_gait(Gait(0, 1.0, 0.085, 0.0), GaitSettings(max_duration=10.0))
    assert not row.settled and math.isfinite(row.U) and row.duration == 10.0


def test_fixed_duration():
    row = run_gait(Gait(0, 2.0, 0.085, 0.0), GaitSettings(duration=20.0))
    assert row.U == simulate(frequency=2.0, amplitude=0.085, duration=20.0, step=GaitSettings().step).U
    assert row.duration == 20.0


def test_row_text_round_trips_to_the_bit():
    row = run_gait(Gait(3, 4.0, 0.08, 0.2), SHORT)
    assert format_row(parse_row(format_row(row), "x")) == format_row(row)
    assert parse_row(format_row(row), "x").U == row.U


def test_task_grouping_and_executor_do_not_change_rows(tmp_path):
    grid = small_grid()
    gaits = grid.gaits
    one = [r for rows in SerialExecutor().run(plan_tasks(gaits, SHORT, 1e-9, 1), SHORT) for r in rows]
    many = list(SerialExecutor().run([Task(gaits)], SHORT))[0]
    ex = ProcessExecutor(2)
    try:
        pooled = [r for rows in ex.run(plan_tasks(gaits, SHORT, 1e-9, 2), SHORT) for r in rows]
    finally:
        ex.close()
    text = [sorted(format_row(r) for r in rows) for rows in (one, many, pooled)]
    assert len(plan_tasks(gaits, SHORT, 1e-9, 1)) == len(gaits) and len(text[0]) == len(gaits)
    assert text[0] == text[1] == text[2]


class Recording(SerialExecutor):
    """Serial, but remembers the gaits it was given, and can stop after some tasks like a Ctrl-C."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.seen: list[int] = []
        self.stop_after = stop_after

    def run(self, tasks, settings):
        for n, task in enumerate(tasks):
            if self.stop_after is not None and n == self.stop_after:
                raise KeyboardInterrupt
            self.seen += [g.i for g in task.gaits]
            yield from super().run([task], settings)


def test_resume_recomputes_nothing_and_ends_identical(tmp_path):
    grid = small_grid()
    whole, part = tmp_path / "whole", tmp_path / "part"
    with hold_folder(whole):
        run_sweep(grid, SHORT, SerialExecutor(), whole, task_seconds=1e-9, progress=None)
    first = Recording(stop_after=5)
    with hold_folder(part), pytest.raises(KeyboardInterrupt):
        run_sweep(grid, SHORT, first, part, task_seconds=1e-9, progress=None)
    with open(part / "rows.csv", "a") as fh:
        fh.write("11,5.0,0.09,0.2,0.3")  # a line cut short by the interrupt
    done, _ = read_rows(part / "rows.csv")
    assert sorted(done) == sorted(first.seen) and len(done) == 5
    again = Recording()
    with hold_folder(part, resume=True):
        run_sweep(grid, SHORT, again, part, resume=True, task_seconds=1e-9, progress=None)
    assert sorted(again.seen) == sorted(set(range(len(grid))) - set(done))
    assert (part / "rows.csv").read_bytes() == (whole / "rows.csv").read_bytes()


def test_resume_refuses_other_settings(tmp_path):
    grid = small_grid()
    with hold_folder(tmp_path):
        run_sweep(grid, SHORT, SerialExecutor(), tmp_path, progress=None)
        with pytest.raises(UsageError, match="max_duration"):
            run_sweep(grid, GaitSettings(max_duration=9.0), SerialExecutor(), tmp_path, resume=True, progress=None)
        other = make_grid("4:5:3", "0.06,0.08", "0,0.2")[0]
        with pytest.raises(UsageError, match="axes"):
            run_sweep(other, SHORT, SerialExecutor(), tmp_path, resume=True, progress=None)


def test_rows_writer_refuses_a_foreign_file(tmp_path):
    (tmp_path / "rows.csv").write_text("t,x,y\n1,2,3\n")
    with pytest.raises(UsageError, match="first line"):
        RowWriter(tmp_path, resume=True)
    assert HEADER.startswith("i,f,a,b,U,settled,Sw,turning_radius,P1,P2,PTP1,PTP2,COT")


def test_folder_is_held(tmp_path):
    with hold_folder(tmp_path), pytest.raises(UsageError, match="in use"), hold_folder(tmp_path):
        pass


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--frequency", "5:1:3"], "reversed"),
        (["--frequency", "1:5:0"], "empty range"),
        (["--amplitude", "-0.05"], "positive"),
        (["--set", "nosuch=1"], "unknown parameter 'nosuch'"),
        (["--set", "nu1=2"], "use --frequency"),
        (["--frequency", "30"], "accepted range"),
        (["--max-duration", "-1"], "positive"),
        (["--scheduler", "local:0"], "local:N"),
        (["--scheduler", "tcp://127.0.0.1:9"], "cannot connect"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_any_work(tmp_path, capsys, argv, said):
    out = tmp_path / "out"
    assert run(main, [*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not (out / "rows.csv").exists()


def test_fit_with_unknown_parameter_is_refused(tmp_path, capsys):
    fit = tmp_path / "fit.json"
    fit.write_text('{"parameters": {"c_d0": 2.0, "c_zz": 1.0}}')
    assert run(main, ["--fit", str(fit), "--out", str(tmp_path / "o")]) == 2
    assert "c_zz" in capsys.readouterr().err


def test_command_writes_rows_figures_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["--frequency", "4,5", "--amplitude", "0.06,0.09", "--max-duration", "40", "--workers", "1"]
    assert run(main, [*argv, "--set", "c_d0=2.0", "--out", str(out)]) == 0
    rows, _ = read_rows(out / "rows.csv")
    assert len(rows) == 4 and all(r.settled for r in rows.values())
    for name in ("speed_map.png", "swimming_number.png", "table.md", "sweep.json"):
        assert (out / name).stat().st_size > 0
    assert "gaits" in capsys.readouterr().err
    assert run(main, [*argv, "--set", "c_d0=2.0", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert run(main, [*argv, "--set", "c_d0=2.0", "--out", str(out), "--resume"]) == 0
    assert run(main, [*argv, "--out", str(out), "--resume"]) == 2  # another fish: c_d0 differs
    assert "params" in capsys.readouterr().err


def test_measured_points_and_figures(tmp_path):
    from werofi_cg.report.sweep_figures import markdown_table, speed_map, swimming_number
    from werofi_cg.sweep.measured import measured_points

    points = measured_points(ROOT / "src/werofi_cg/data/demo", 0.5585)
    assert len(points) == 11 and all(math.isfinite(m.U) and 0.02 < m.U < 1.0 for m in points)
    rows = [run_gait(g, SHORT) for g in small_grid().gaits]
    for draw, name in ((speed_map, "map.png"), (swimming_number, "sw.png")):
        assert draw(rows, points, tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    table = markdown_table(rows)
    assert table.count("| 4 |") == 2 and "*" in table  # two biases; 4 Hz does not settle in 8 s
