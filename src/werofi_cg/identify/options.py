"""The identification's options checked in one place: the string ones (each a ``Literal``), the screen's box."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Literal, get_args

from werofi_cg.errors import UsageError

Objective = Literal["l1", "lsq", "lsq-position"]
Solver = Literal["trust-region", "ipopt"]
Hessian = Literal["auto", "gauss-newton", "limited-memory"]

OBJECTIVES: tuple[str, ...] = get_args(Objective)
SOLVERS: tuple[str, ...] = get_args(Solver)
HESSIANS: tuple[str, ...] = get_args(Hessian)


def check_choice(option: str, value: object, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``; otherwise a UsageError naming ``option``."""
    if value not in choices:
        raise UsageError(f"{option} {value!r}: expected one of {', '.join(choices)}")
    return str(value)


def check_screen_box(bounds: Iterable[tuple[str, float, float]]) -> None:
    """A UsageError unless every (name, lower, upper) is finite: ``--multistart`` screens that box (starts.py)."""
    unbounded = [name for name, lo, hi in bounds if not math.isfinite(hi - lo)]
    if unbounded:
        raise UsageError(
            f"--multistart: {', '.join(unbounded)} has an infinite bound and the screen needs a box; "
            "give finite --bounds NAME=LO:HI"
        )
