"""Where the gaits run: in this process, on local processes, or on a Dask cluster.

Gaits are grouped into tasks of about ``task_seconds`` of compiled work, so that a task
is worth sending (a Dask round trip costs milliseconds, a short gait about as much)
while a long gait is a task of its own. The cost of a gait is estimated before it runs
(MODEL.md Sec. 5: it settles after some 60 tail beats); the grouping changes only how
work is shared out, never a row, since each row depends on its gait and the settings
alone. Every executor yields the rows of each task as it completes, in any order.

Local processes are forked from this one (the compiled model is already loaded; the
process is single-threaded here) and ignore SIGINT: Ctrl-C reaches the sweep, which
stops handing out tasks, lets the running ones end and keeps every row received.

Workers die with their parent. A worker asks the kernel for SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux, through ctypes), runs a watchdog thread that polls
its parent's pid (everywhere; a LocalCluster's workers, started from the nannies' threads,
only that) and closes the lock descriptors it inherited (outputs.close_inherited): a
``kill -9`` of a sweep, bootstrap or coverage study then leaves no process computing on
and no output folder "in use".
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from werofi_cg import limits
from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.model.compiled import compiled
from werofi_cg.outputs import close_inherited
from werofi_cg.sweep.gait import CHUNK_S, GaitSettings, Row, check_model, run_gait
from werofi_cg.sweep.grid import Gait

#: Compiled work per RK4 step, the marker speed included (measured on the 2-core bench machine).
STEP_COST_S = 2.0e-6
#: Tail beats until a gait settles (measured: 42 at 5 Hz and 9 cm to 90 at 3.5 Hz and 5.5 cm).
SETTLE_CYCLES = 60.0
#: Give each worker at least this many tasks, so that the last ones even out.
TASKS_PER_WORKER = 4
CONNECT_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class Task:
    """Gaits computed one after another by one worker."""

    gaits: tuple[Gait, ...]


def estimated_seconds(gait: Gait, settings: GaitSettings) -> float:
    """Compiled work a gait is expected to take [s], from its expected simulated time."""
    if settings.duration is not None:
        simulated = settings.duration
    else:
        simulated = min(settings.max_duration, SETTLE_CYCLES / gait.frequency + CHUNK_S)
    return simulated / settings.step * STEP_COST_S


def plan_tasks(gaits: Sequence[Gait], settings: GaitSettings, task_seconds: float, workers: int) -> list[Task]:
    """Consecutive gaits grouped into tasks of about ``task_seconds`` each (one gait when it is longer)."""
    costs = [estimated_seconds(g, settings) for g in gaits]
    target = min(task_seconds, sum(costs) / max(1, TASKS_PER_WORKER * workers))
    tasks: list[Task] = []
    group: list[Gait] = []
    spent = 0.0
    for gait, cost in zip(gaits, costs):
        group.append(gait)
        spent += cost
        if spent >= target:
            tasks.append(Task(tuple(group)))
            group, spent = [], 0.0
    if group:
        tasks.append(Task(tuple(group)))
    return tasks


def run_task(task: Task, settings: GaitSettings) -> list[Row]:
    """The rows of a task's gaits; a gait whose integration blows up is a row of NaN, not settled."""
    model = compiled(Path(settings.generated)) if settings.generated else compiled()
    check_model(settings, model)
    rows = []
    for gait in task.gaits:
        try:
            rows.append(run_gait(gait, settings, model))
        except SimulationError:
            rows.append(Row(gait.i, gait.frequency, gait.amplitude, gait.bias, math.nan, False, math.nan, math.nan))
    return rows


class SerialExecutor:
    """Every task in this process, in order (``--workers 1``; also the reference the tests compare with)."""

    workers = 1
    name = "serial"

    def run(self, tasks: Sequence[Task], settings: GaitSettings) -> Iterator[list[Row]]:
        for task in tasks:
            yield run_task(task, settings)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``fn`` of each item, in order (any picklable module-level ``fn``: identify's starts and refits)."""
        return [fn(item) for item in items]

    def close(self) -> None:
        pass


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent: int, signal_too: bool = True) -> None:
    """Make this process die when ``parent`` (its parent's pid) does; exit at once if it already has.

    Two guards: on Linux, PR_SET_PDEATHSIG (SIGKILL) when ``signal_too`` (the kernel sends it
    when the *thread* that started us ends, so only where that is the parent's lasting
    thread); and everywhere a daemon thread that checks every second whether the parent
    changed (it has when the parent died: the orphan is adopted by another process).
    """
    if signal_too and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watchdog below still holds
    if os.getppid() != parent:  # the parent died before the guards were armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="werofi-parent-watchdog", daemon=True).start()


def _worker_init(parent: int) -> None:
    # The pool starts its workers from the thread that submits (the main one) or from its
    # manager thread, both alive as long as the pool: the parent-death signal is safe here.
    die_with_parent(parent)
    close_inherited()  # the parent's output locks: its death must free them
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the CLI's handler, inherited by fork


def _dask_worker_dies_with_parent() -> None:
    # A LocalCluster's worker processes are started by nannies in this process, from
    # threads of their own: the watchdog alone (the parent-death signal could fire early).
    die_with_parent(os.getppid(), signal_too=False)


class ProcessExecutor:
    """Tasks on ``workers`` forked local processes (the default: one per available core)."""

    name = "local processes"

    def __init__(self, workers: int, start_method: str = "fork") -> None:
        # identify's jobs need "spawn": a fit leaves the compiled loops' threads, which a fork would deadlock on.
        self.workers = workers
        context = multiprocessing.get_context(start_method)
        self._pool = ProcessPoolExecutor(workers, context, initializer=_worker_init, initargs=(os.getpid(),))

    def run(self, tasks: Sequence[Task], settings: GaitSettings) -> Iterator[list[Row]]:
        pending = {self._pool.submit(run_task, task, settings) for task in tasks}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``fn`` of each item on the workers, results in the items' order."""
        return list(self._pool.map(fn, items))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Tasks on a Dask distributed cluster: ``ADDRESS`` of a scheduler, or ``local:N`` for a LocalCluster."""

    def __init__(self, scheduler: str) -> None:
        from distributed import Client, LocalCluster

        self.cluster: Any = None
        if scheduler.startswith("local:"):
            n = _local_workers(scheduler)
            self.cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: 8787 may be another cluster's
                scheduler_kwargs={"dashboard": False},
                silence_logs=logging.ERROR,
            )
            self.client = Client(self.cluster)
            self.client.run(_dask_worker_dies_with_parent)
        else:
            self.client = _connect(Client, scheduler)
        self.workers = max(1, len(self.client.scheduler_info()["workers"]))
        self.name = f"Dask at {scheduler}"

    def run(self, tasks: Sequence[Task], settings: GaitSettings) -> Iterator[list[Row]]:
        from distributed import as_completed

        futures = [self.client.submit(run_task, task, settings, pure=False) for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            self.client.cancel([f for f in futures if not f.done()])

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``fn`` of each item on the cluster, results in the items' order."""
        return self.client.gather(self.client.map(fn, list(items), pure=False))

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _local_workers(scheduler: str) -> int:
    text = scheduler.partition(":")[2]
    if not (text.isascii() and text.isdigit() and len(text) <= 9) or int(text) < 1:
        raise UsageError(f"--scheduler {scheduler!r}: expected local:N with N >= 1 workers, e.g. local:2")
    limits.check_workers(int(text), "--scheduler local:N, N =")
    return int(text)


def _connect(client_class: Any, address: str) -> Any:
    """A Client of the scheduler at ``address`` with at least one worker, or a one-line UsageError."""
    try:
        client = client_class(address, timeout=f"{CONNECT_TIMEOUT_S:g}s")
    except Exception as exc:  # OSError, TimeoutError, ValueError of a malformed address, ...
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"--scheduler {address}: cannot connect within {CONNECT_TIMEOUT_S:g} s ({reason})") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except Exception:
        client.close()
        raise UsageError(f"--scheduler {address}: the scheduler has no workers") from None
    return client


def make_executor(
    scheduler: str | None, workers: int | None, start_method: str = "fork"
) -> SerialExecutor | ProcessExecutor | DaskExecutor:
    """The executor the options name: Dask when ``scheduler`` is given, else local processes (1: serial)."""
    if scheduler is not None:
        return DaskExecutor(scheduler)
    n = workers if workers is not None else len(os.sched_getaffinity(0))
    if n < 1:
        raise UsageError(f"--workers {n}: expected at least 1")
    limits.check_workers(n, "--workers")
    return SerialExecutor() if n == 1 else ProcessExecutor(n, start_method)


__all__ = [
    "DaskExecutor",
    "ProcessExecutor",
    "SerialExecutor",
    "Task",
    "die_with_parent",
    "make_executor",
    "plan_tasks",
]
__all__ += ["run_task"]
