"""The errors a user can cause, each with a one-line message."""

from __future__ import annotations


class UsageError(ValueError):
    """Bad input: an option, a parameter, a file. The message names it and what was expected."""


class SimulationError(RuntimeError):
    """The integration failed (NaN or blow-up), typically a step too coarse for the dynamics."""
