"""Sweep throughput and Dask scaling (``python -m bench.sweep_bench``; part of ``make bench``).

1. A 10 x 8 grid (1-5 Hz x 5.5-9 cm) of 20 s swims at a fixed duration (no settling),
   on all local cores (forked processes, the sweep's default), wall time from the
   executor's start to the sorted rows file, against the same sweep serially. Reported
   as swims per second per core; the issue's target is under 5 s on the 2-core machine.
2. Scaling from 1 to 2 workers on a Dask LocalCluster (processes, one thread each) on
   400 gaits of 30 s, cut into tasks of about 0.25 s of compiled work so that there are
   many. The clusters' start-up (seconds) is not timed: it is paid once per sweep. The
   1- and 2-worker rows files must be the same bytes, or the bench refuses the numbers.

Repeats alternate between the compared runs, so drift in the machine's load hits both.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

from bench.table import Row, row, table, yes
from werofi_cg.sweep.executor import DaskExecutor, ProcessExecutor, SerialExecutor, plan_tasks
from werofi_cg.sweep.gait import GaitSettings
from werofi_cg.sweep.grid import Grid, make_grid
from werofi_cg.sweep.run import hold_folder, run_sweep

THROUGHPUT_GRID = ("1:5:10", "0.055:0.09:8", "0")
THROUGHPUT_S = 20.0
TARGET_S = 5.0
SCALING_GRID = ("1:5:20", "0.055:0.09:20", "0")
SCALING_S = 30.0
SCALING_TASK_S = 0.25
REPEATS = 3


def _sweep(grid: Grid, settings: GaitSettings, make: object, task_seconds: float = 1.0) -> tuple[float, bytes]:
    """Wall time of one sweep (executor start included) and its rows file."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "sweep"
        start = time.perf_counter()
        executor = make()
        try:
            with hold_folder(folder):
                run_sweep(grid, settings, executor, folder, task_seconds=task_seconds, progress=None)
        finally:
            executor.close()
        return time.perf_counter() - start, (folder / "rows.csv").read_bytes()


def throughput(repeats: int = REPEATS) -> dict[str, object]:
    grid = make_grid(*THROUGHPUT_GRID)[0]
    settings = GaitSettings(duration=THROUGHPUT_S)
    cores = len(os.sched_getaffinity(0))
    _sweep(grid, settings, SerialExecutor)  # warm-up: model loaded, caches filled
    par, ser, same = [], [], True
    for _ in range(repeats):
        t_par, rows_par = _sweep(grid, settings, lambda: ProcessExecutor(cores))
        t_ser, rows_ser = _sweep(grid, settings, SerialExecutor)
        par.append(t_par)
        ser.append(t_ser)
        same &= rows_par == rows_ser
    best = min(par)
    return {
        "gaits": len(grid),
        "swim_s": THROUGHPUT_S,
        "cores": cores,
        "parallel_s": par,
        "serial_s": ser,
        "identical_rows": same,
        "swims_per_s_per_core": len(grid) / sorted(par)[len(par) // 2] / cores,
        "swims_per_s_per_core_best": len(grid) / best / cores,
        "target_s": TARGET_S,
    }


def scaling(repeats: int = REPEATS) -> dict[str, object]:
    logging.getLogger("distributed").setLevel(logging.ERROR)  # closing one cluster restores INFO for the other
    grid = make_grid(*SCALING_GRID)[0]
    settings = GaitSettings(duration=SCALING_S)
    tasks = len(plan_tasks(grid.gaits, settings, SCALING_TASK_S, 2))
    times: dict[int, list[float]] = {1: [], 2: []}
    rows: dict[int, bytes] = {}
    clusters = {n: DaskExecutor(f"local:{n}") for n in (1, 2)}
    try:
        for _ in range(repeats):
            for n, executor in clusters.items():
                t, rows[n] = _sweep(grid, settings, lambda e=executor: _Borrowed(e), SCALING_TASK_S)
                times[n].append(t)
    finally:
        for executor in clusters.values():
            executor.close()
    if rows[1] != rows[2]:
        raise SystemExit("bench: the 1- and 2-worker sweeps wrote different rows; not reporting a ratio")
    med = {n: sorted(ts)[len(ts) // 2] for n, ts in times.items()}
    return {"gaits": len(grid), "swim_s": SCALING_S, "tasks": tasks, "seconds": times, "ratio": med[1] / med[2]}


class _Borrowed:
    """An executor used by one sweep and closed by its owner (the clusters outlive the repeats)."""

    def __init__(self, inner: DaskExecutor) -> None:
        self.inner, self.workers = inner, inner.workers

    def run(self, tasks: object, settings: GaitSettings) -> object:
        return self.inner.run(tasks, settings)

    def close(self) -> None:
        pass


def run() -> dict[str, object]:
    return {"throughput": throughput(), "scaling": scaling()}


def rows(res: dict) -> list[Row]:
    th, sc = res["throughput"], res["scaling"]
    par, ser = sorted(th["parallel_s"]), sorted(th["serial_s"])
    p_med, s_med = par[len(par) // 2], ser[len(ser) // 2]
    s1, s2 = (sorted(sc["seconds"][n]) for n in (1, 2))
    return [
        row(
            f"sweep {th['gaits']} swims x {th['swim_s']:g} s, {th['cores']} processes",
            p_med,
            par[0],
            f"same, serial {s_med:.2f} s",
            s_med / p_med,
            f"< {TARGET_S:g} s: {yes(p_med < TARGET_S)}",
        ),
        row(
            f"  {th['swims_per_s_per_core']:.1f} swims/s/core",
            p_med / th["gaits"],
            None,
            "(per swim, wall)",
            None,
        ),
        row(
            f"Dask LocalCluster {sc['gaits']} gaits x {sc['swim_s']:g} s ({sc['tasks']} tasks), 2 workers",
            s2[len(s2) // 2],
            s2[0],
            f"1 worker {s1[len(s1) // 2]:.2f} s",
            sc["ratio"],
            "(1 -> 2 worker ratio)",
        ),
    ]


def notes(res: dict) -> list[str]:
    th, sc = res["throughput"], res["scaling"]
    return [
        f"Sweep: processes forked per sweep (start-up included); rows identical to the serial run: "
        f"{th['identical_rows']}. Dask: cluster start-up not timed; 1- and 2-worker rows identical; "
        f"{sc['tasks']} tasks of about {SCALING_TASK_S:g} s.",
    ]


def main() -> int:
    res = run()
    print(table(rows(res)))
    print("\n".join(notes(res)))
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
