"""Bounds on every size a user can ask for, checked before the work, each saying what it would cost.

A typo (``--bootstrap 1000000000``, ``--frequency 1:5:100000000``, ``--rate 1e9``, a CSV
of 12 million rows) must end in one line naming the option or file and what it would take,
not in hours of work, a MemoryError or a machine swapping. Each bound is far above what
the tool's studies use and can be raised for a machine or study that needs more through
the environment variable its message names (``WEROFI_MAX_<NAME>=N``); a bound is a
guard against slips, not a judgement of what is reasonable.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

from werofi_cg.errors import UsageError
from werofi_cg.numbers import parse_number


@dataclass(frozen=True)
class Limit:
    """One bound: its name (environment variable WEROFI_MAX_<name>), default and unit."""

    name: str
    default: float
    unit: str

    @property
    def variable(self) -> str:
        return f"WEROFI_MAX_{self.name}"

    def value(self) -> float:
        """The bound in force: the default, or the environment variable's (a positive number)."""
        text = os.environ.get(self.variable)
        if text is None:
            return self.default
        value = parse_number(text, f"environment variable {self.variable}")
        if value <= 0:
            raise UsageError(f"environment variable {self.variable} must be a positive number, got {text!r}")
        return value

    def check(self, n: float, what: str, cost: str, fail: Callable[[str], Exception] = UsageError) -> None:
        """Refuse ``n`` above the bound with ``fail(message)``; ``what`` names the option or file, ``cost`` the work."""
        bound = self.value()
        if not n <= bound:  # NaN too
            head = f"{what}: " if what else ""
            raise fail(
                f"{head}{n:.4g} {self.unit} {cost}; at most {bound:.4g} are accepted "
                f"(set {self.variable}={_example(n)} to allow more)"
            )


def _example(n: float) -> str:
    return f"{n:.0f}" if n < 1e15 else f"{n:.3g}"


#: A sweep's gaits: 1e5 gaits of a settled swim are hours of compiled work on a few cores.
GAITS = Limit("GAITS", 100_000, "gaits")
#: Bootstrap refits: each is a whole fit of the data set again.
BOOTSTRAP = Limit("BOOTSTRAP", 10_000, "refits")
#: Multistart starts: a screen of max(64, 16 N) simulations of every run, then up to N fits.
MULTISTART = Limit("MULTISTART", 1_000, "starts")
#: Data rows of one track CSV: 2e6 is over 9 hours at 60 Hz, 33 min at 1 kHz.
ROWS = Limit("ROWS", 2_000_000, "rows")
#: Experiments of one data set (or one synth run).
EXPERIMENTS = Limit("EXPERIMENTS", 1_000, "experiments")
#: Local worker processes per available core.
WORKERS_PER_CORE = Limit("WORKERS_PER_CORE", 4, "workers per core")
#: Bytes of one input file read whole (a track CSV, a manifest, a fit.json).
FILE_BYTES = Limit("FILE_BYTES", 512 * 2**20, "bytes")
#: Seconds the derivation of a model with --effects may take (SymPy in a child process).
DERIVE_SECONDS = Limit("DERIVE_SECONDS", 300.0, "s")

#: Reading a track costs about this long and this much memory per data row: measured with
#: ``python -m bench.read_bench`` (1e6 rows of t,x,y, 2-core machine under load: 4.4 us, 483 bytes).
ROW_READ_S = 4.5e-6
ROW_BYTES = 500


def hours(seconds: float) -> str:
    """A duration in the unit a person reads it in."""
    if seconds < 120:
        return f"{seconds:.3g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    if seconds < 172800:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 86400:.3g} days"


def size(n_bytes: float) -> str:
    """A memory size in the unit a person reads it in."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} bytes"


def check_rows(n_rows: float, what: str, fail: Callable[[str], Exception] = UsageError) -> None:
    """Refuse a track of more than ROWS data rows, saying what reading it would take."""
    ROWS.check(
        n_rows,
        what,
        f"(about {size(n_rows * ROW_BYTES)} of memory and {hours(n_rows * ROW_READ_S)} to read, then simulated "
        "at every sample)",
        fail,
    )


def check_repeats(multistart: int, bootstrap: int) -> None:
    """Refuse ``--multistart`` and ``--bootstrap`` counts above their bounds, saying what they would take."""
    if multistart > 0:
        screen = 2 ** math.ceil(math.log2(max(64, 16 * multistart)))
        MULTISTART.check(
            multistart,
            "--multistart",
            f"(a screen of {screen:.3g} simulations of every identify run, then up to {multistart:.3g} fits; "
            f"its points alone take {size(screen * 16 * 8)})",
        )
    if bootstrap > 0:
        BOOTSTRAP.check(
            bootstrap, "--bootstrap", f"(each a refit of the whole data set: {bootstrap:.3g} times the fit's work)"
        )


def check_workers(n: int, what: str) -> None:
    """Refuse more worker processes than WORKERS_PER_CORE times the available cores."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    bound = WORKERS_PER_CORE.value() * cores
    if n > bound:
        raise UsageError(
            f"{what} {n}: {n} processes on {cores} cores (each loads the compiled model, some 100 MB, and they "
            f"share the cores: no faster than {cores}); at most {bound:.0f} are accepted "
            f"(set {WORKERS_PER_CORE.variable}={math.ceil(n / cores)} to allow more)"
        )


__all__ = ["BOOTSTRAP", "DERIVE_SECONDS", "EXPERIMENTS", "FILE_BYTES", "GAITS", "MULTISTART", "ROWS", "Limit"]
__all__ += ["check_repeats", "check_rows", "check_workers", "hours", "size"]
