"""A comparison from fish files to results: load the designs, match their amplitude, run their gaits.

``prepare`` loads each fish (model/fishes.py: a malformed file is refused there, one line),
solves each design's actuation so that its tail tip reaches the amplitude at the reference
frequency (model/amplitude.py; an amplitude one of them cannot reach is refused), and makes
the jobs: every design at every frequency, and, for the first design when it has an elastic
spine, the lowest frequency once more with the spine's stiffness at 0 (the verdict on power
smoothness says what the spine does). ``run`` computes the jobs on an executor
(sweep/executor.py), journalling each result as it arrives (journal.py) so that ``--resume``
continues.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, TextIO

from werofi_cg.compare import journal
from werofi_cg.compare.gaits import GaitJob, GaitResult, run_job
from werofi_cg.compare.table import Design
from werofi_cg.errors import UsageError
from werofi_cg.model.amplitude import Matched, match_amplitude
from werofi_cg.model.compiled import compiled
from werofi_cg.model.fishes import fish_model
from werofi_cg.model.layout import fish_layout


@dataclass(frozen=True)
class Settings:
    """What the comparison is run at (the command line's options)."""

    frequencies: tuple[float, ...]
    amplitude: float  # m
    reference_frequency: float  # Hz
    loss: tuple[tuple[str, float], ...]  # the servo-loss parameters, every servo
    step: float = 1 / 300
    max_duration: float = 300.0


@dataclass(frozen=True)
class Plan:
    """The designs and what is to be computed."""

    designs: tuple[Design, ...]
    folders: tuple[str, ...]
    matched: tuple[Matched, ...]
    jobs: tuple[GaitJob, ...]
    explain: tuple[GaitJob, ...]  # by design index: the first design without its spine, if it has one


def prepare(fishes: Sequence[str], settings: Settings, quiet: bool = False) -> Plan:
    """Load the designs, match their amplitudes and make the jobs (module docstring)."""
    folders = [fish_model(f, quiet=quiet) for f in fishes]
    models = [compiled(g) for g in folders]
    layouts = [fish_layout(m) for m in models]
    names = [lay.name for lay in layouts]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UsageError(f"--fish: two designs are named {twice[0]!r}; give each fish its own name in its file")
    matched = [match_amplitude(m, settings.amplitude, settings.reference_frequency) for m in models]
    designs = tuple(
        Design(lay.name, tuple(s.name for s in lay.servos), lay.body_length, mt.scale, mt.value, mt.tip)
        for lay, mt in zip(layouts, matched)
    )
    jobs = tuple(
        GaitJob(
            design=k,
            generated=str(folders[k]),
            frequency=f,
            amplitude=settings.amplitude,
            command=matched[k].command,
            params=matched[k].params,
            loss=settings.loss,
            step=settings.step,
            max_duration=settings.max_duration,
        )
        for k in range(len(folders))
        for f in settings.frequencies
    )
    spine = _group(models[0], "spine")
    explain = ()
    if spine:
        first = jobs[0]
        explain = (replace(first, params=first.params + tuple((name, 0.0) for name in spine)),)
    return Plan(designs, tuple(str(g) for g in folders), tuple(matched), jobs, explain)


def _group(model: Any, group: str) -> tuple[str, ...]:
    return tuple(n for n, info in model.param_info.items() if info.group == group)


def run(
    jobs: Sequence[GaitJob], executor: Any, resume: bool = False, stream: TextIO | None = None
) -> dict[GaitJob, GaitResult]:
    """Every job's result: journalled ones (with ``resume``), the rest on ``executor``, in batches."""
    stream = stream if stream is not None else sys.stderr
    results: dict[GaitJob, GaitResult] = {}
    if resume:
        for job in jobs:
            found = journal.load(job)
            if found is not None:
                results[job] = found
        if results:
            stream.write(f"compare: resuming: {len(results)} of {len(jobs)} gaits already computed\n")
    todo = [j for j in jobs if j not in results]
    start = time.perf_counter()
    batch = max(1, 2 * int(getattr(executor, "workers", 1)))
    for k in range(0, len(todo), batch):
        chunk = todo[k : k + batch]
        for job, result in zip(chunk, executor.map(run_job, chunk)):
            journal.save(result)
            results[job] = result
        done = k + len(chunk)
        stream.write(f"compare: {done}/{len(todo)} gaits in {time.perf_counter() - start:.1f} s\n")
        stream.flush()
    return results


__all__ = ["Plan", "Settings", "prepare", "run"]
