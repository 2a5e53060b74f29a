"""What every command line shares: one-line errors with exit code 2, interrupts, NAME=VALUE options."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.numbers import parse_number
from werofi_cg.outputs import os_error_message, published, write_atomic
from werofi_cg.strict_options import strict

EXIT_USAGE = 2
EXIT_SIGINT = 128 + signal.SIGINT  # 130, what a shell reports for Ctrl-C
EXIT_SIGTERM = 128 + signal.SIGTERM  # 143


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(EXIT_USAGE)

    def add_argument(self, *args, **kwargs):  # noqa: D102 -- ASCII numbers, single options once
        return super().add_argument(*args, **strict(args, kwargs))


class Terminated(BaseException):  # noqa: N818 -- like KeyboardInterrupt, it is not an error
    """Raised by the SIGTERM handler of :func:`run`, so that ``finally`` and ``with`` clean up."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def _user_error(exc: BaseException) -> bool:
    from werofi_cg.measurements.errors import DataError  # not dataset: a refusal need not import SciPy

    return isinstance(exc, UsageError | DataError | SimulationError)


def _interrupted(prog: str, before: int) -> str:
    done = published()[before:]
    what = "nothing was written" if not done else f"already written: {', '.join(map(str, done))}"
    return f"{prog}: interrupted; {what}\n"


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main`` and return its exit code; what a user causes never ends in a traceback.

    A user error is one line on stderr and exit code 2. Ctrl-C (SIGINT) and SIGTERM end
    in one line and 130 / 143, after the ``with`` blocks of the outputs (werofi_cg.outputs)
    removed what the run had not published: the SIGTERM handler raises, because Python's
    default for SIGTERM kills the process without running any cleanup.
    """
    prog = main.__module__.rsplit(".", 1)[-1]
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    before = len(published())
    try:
        return main(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(_interrupted(prog, before))
        return EXIT_SIGINT
    except Terminated:
        sys.stderr.write(_interrupted(prog, before))
        return EXIT_SIGTERM
    except Exception as exc:
        if (line := os_error_message(exc)) is None and not _user_error(exc):
            raise
        sys.stderr.write(f"{prog}: error: {line or exc}\n")
        return EXIT_USAGE
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def parse_sets(items: list[str], option: str = "--set") -> dict[str, float]:
    """``NAME=VALUE`` pairs of ``option`` into a dict (names are checked by the model); each name once."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"{option} {item!r}: expected NAME=VALUE, e.g. {option} c_d0=2.0")
        number = parse_number(value, f"{option} {item!r}: VALUE")  # one line naming the option
        if name in out:
            raise UsageError(f"{option} {name}: given twice ({out[name]:g} and {number:g})")
        out[name] = number
    return out


def add_step_options(ap: argparse.ArgumentParser) -> None:
    """``--tol M`` and ``--step S``: the RK4 step from a tolerance on the marker track, or fixed."""
    ap.add_argument(
        "--tol",
        type=float,
        default=1e-4,
        metavar="M",
        help="keep the simulated marker within M metres of the converged track over each run "
        "(default 1e-4, 0.1 mm); the step is chosen once per run and then stays fixed",
    )
    ap.add_argument(
        "--step", type=float, default=None, metavar="S", help="a fixed RK4 step in seconds instead of --tol"
    )


def check_step_options(args: argparse.Namespace) -> None:
    """Refuse a non-positive or non-finite --tol or --step, and both given at once."""
    if not (args.tol > 0 and math.isfinite(args.tol)):
        raise UsageError(f"--tol must be a positive number of metres, got {args.tol!r}")
    if args.step is not None and not (args.step > 0 and math.isfinite(args.step)):
        raise UsageError(f"--step must be a positive number, got {args.step!r}")
    if args.step is not None and args.tol != 1e-4:
        raise UsageError("--step and --tol: give one (a fixed step ignores the tolerance)")


def add_effects_option(ap: argparse.ArgumentParser) -> None:
    """``--effects DIR`` (repeatable): the model with the effect files of DIR after the library's."""
    ap.add_argument(
        "--effects",
        action="append",
        default=[],
        metavar="DIR",
        help="load the effect files (*.py) of DIR, repeatable; the extended model is derived and compiled on "
        "first use and cached (python -m werofi_cg.effect new NAME --out DIR writes a template)",
    )


def select_model(effects: list[str], quiet: bool = False) -> dict[str, object]:
    """Make the model of ``--effects`` the one in use (the library's when none); what a result file records.

    Call it after the cheap option checks and before anything loads the model.
    """
    from werofi_cg.model import compiled as compiled_model
    from werofi_cg.model.extended import effect_files, extended_model

    if any(not folder for folder in effects):
        raise UsageError("--effects: expected a folder, got an empty string")
    generated = extended_model([Path(f) for f in effects], quiet=quiet) if effects else None
    compiled_model.use(generated)
    model = compiled_model.compiled()
    return {
        "effects": [str(f) for f in effects],
        "effect_files": [p.name for p in effect_files([Path(f) for f in effects])] if effects else [],
        "model_c_sha256": model.manifest.get("c_sha256"),
    }


__all__ = [
    "EXIT_USAGE",
    "Parser",
    "Terminated",
    "add_effects_option",
    "parse_sets",
    "run",
    "select_model",
    "write_atomic",
]
