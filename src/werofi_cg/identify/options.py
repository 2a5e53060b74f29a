"""The identification's string options, each a ``Literal`` checked in one place."""

from __future__ import annotations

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
