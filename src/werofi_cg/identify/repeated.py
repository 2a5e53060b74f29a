"""Repeated solves of one fit on an executor: the multistart's starts, the bootstrap's refits.

Why: starts and refits are independent, a second to a few each, and a fit needs tens of
them; sweep/executor.py already runs such work on local processes or a Dask cluster. A
job carries the fit's options (an unfitted ``Identification.variant``), the data set and
the generated model's folder, never CasADi objects: each worker builds the problem once
per ``token`` (one fit's jobs share it) and keeps it for that fit's later jobs. Every
job's result depends on its inputs alone, so the results are the same, bit for bit,
whichever executor runs them and in whatever order (tests/test_bootstrap.py).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.identify.problem import Problem
from werofi_cg.measurements.dataset import Dataset

# identify.fit's Identification and _Solved: not imported, fit.py imports this module.
Identification = Any
_Solved = Any

_PROBLEMS: dict[str, tuple[Any, Any]] = {}  # token -> (options, Problem), the latest fit's only


def _problem(token: str, options: Identification, dataset: Dataset, generated: str) -> tuple[Any, Problem]:
    """The options and problem of ``token``'s fit in this process, built on first use."""
    if token not in _PROBLEMS:
        from werofi_cg.model.compiled import compiled

        _PROBLEMS.clear()
        model = compiled(Path(generated))
        _PROBLEMS[token] = (options, options._prepare(dataset, model))
    return _PROBLEMS[token]


def _start_job(job: tuple) -> _Solved:
    """One start of a multistart fit (module docstring)."""
    token, options, dataset, generated, theta0, label = job
    fit, prob = _problem(token, options, dataset, generated)
    return fit._solve_one(prob, np.asarray(theta0), label)


def solve_starts(
    fit: Identification, prob: Problem, starts: Sequence[np.ndarray], dataset: Dataset, executor: Any = None
) -> list[_Solved]:
    """Each start solved, in order: in this process, or on ``executor`` when it has workers to spare."""
    labels = [f"start {k + 1}/{len(starts)}" if len(starts) > 1 else fit.solver for k in range(len(starts))]
    if executor is None or getattr(executor, "workers", 1) < 2 or len(starts) < 2:
        return [fit._solve_one(prob, th0, label) for th0, label in zip(starts, labels)]
    token, options, generated = uuid.uuid4().hex, fit.variant(), str(fit.model_.generated)
    return executor.map(_start_job, [(token, options, dataset, generated, th0, lb) for th0, lb in zip(starts, labels)])


def run_jobs(fn: Any, jobs: Sequence[tuple], executor: Any = None) -> list[Any]:
    """``fn`` of each job, in order, on ``executor`` (None: in this process)."""
    if executor is None:
        return [fn(job) for job in jobs]
    return executor.map(fn, list(jobs))


__all__ = ["run_jobs", "solve_starts"]
