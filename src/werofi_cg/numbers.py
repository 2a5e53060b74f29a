"""The one reader of numbers typed by people: CSV cells and command-line options.

Python's ``float`` and ``int`` read far more than a person means: ``0_1`` is 1.0,
``١٢`` (Arabic-Indic digits) is 12, ``nan``, ``inf`` and ``1e999`` are floats, and ``int``
takes any Unicode digit. In a measured track or an option each of those is a typo or
a file that is not what it seems, so numbers here are plain ASCII decimal or scientific
notation only (``12``, ``-0.5``, ``.25``, ``3.``, ``1e-3``, ``+2E6``), finite, with
surrounding blanks allowed. TOML keeps its own number rules (``tomllib``), and the JSON
files the tool reads keep JSON's.
"""

from __future__ import annotations

import math
import re

from werofi_cg.errors import UsageError

#: Plain decimal or scientific notation, ASCII only (re.ASCII: \d is [0-9]).
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
INTEGER = re.compile(r"[+-]?\d+", re.ASCII)
#: Integers beyond this many digits are no count or seed a person means (and Python's
#: int() refuses above 4300 digits anyway, with a message about its own limit).
MAX_INTEGER_DIGITS = 18
#: A cell or option longer than this is not one number (and is not echoed back whole).
MAX_LENGTH = 64


def shown(text: str, limit: int = 24) -> str:
    """``text`` as a message quotes it: repr, cut to ``limit`` characters, never a whole file line."""
    text = str(text)
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def is_number(text: str) -> bool:
    """Whether ``text`` (blanks around it allowed) is plain ASCII decimal or scientific notation."""
    text = text.strip()
    return len(text) <= MAX_LENGTH and NUMBER.fullmatch(text) is not None


def _refusal(what: str, expected: str, got: str) -> UsageError:
    # "--rate must be a number ..., got 'x'"; with no name (argparse adds its own), "expected a number ...".
    head = f"{what} must be {expected}" if what else f"expected {expected}"
    return UsageError(f"{head}, got {got}")


PLAIN = "a number (a plain number: decimal or scientific notation, e.g. 0.5 or 1e-3)"
FINITE = "a finite number (a plain number, not nan or inf)"


def parse_number(text: str, what: str, infinite: bool = False) -> float:
    """``text`` as a finite float; UsageError naming ``what`` (an option, a file and line) otherwise.

    Parameters
    ----------
    text : str
        E.g. ``"0.085"``, ``"-1e-3"``; blanks around it are ignored.
    what : str
        How the message names the value, e.g. ``"--rate"`` or ``"f1.00.csv line 7: column 'x'"``;
        empty for argparse, which names the option itself.
    infinite : bool
        Also accept ``inf``, ``-inf`` (a bound that is none).

    Raises
    ------
    UsageError
        One line: ``<what> must be a number (a plain number: decimal or scientific notation,
        e.g. 0.5 or 1e-3), got '...'``, or ``must be a finite number`` for nan, inf and
        numbers beyond a float's range.
    """
    if not isinstance(text, str):
        raise _refusal(what, PLAIN, type(text).__name__)
    stripped = text.strip()
    word = stripped.lower().lstrip("+-")
    if infinite and word in ("inf", "infinity"):
        return float(stripped)  # a bound: "no bound" is a value here
    if word in ("nan", "inf", "infinity"):
        raise _refusal(what, FINITE, shown(stripped))
    if not is_number(stripped):
        raise _refusal(what, PLAIN, shown(text))
    value = float(stripped)
    if not math.isfinite(value):
        raise _refusal(what, FINITE, f"{shown(stripped)}, beyond a float's range (about 1.8e308)")
    return value


def parse_integer(text: str, what: str) -> int:
    """``text`` as an int of ASCII digits (optional sign), at most MAX_INTEGER_DIGITS of them."""
    if not isinstance(text, str):
        raise _refusal(what, "an integer", type(text).__name__)
    stripped = text.strip()
    if INTEGER.fullmatch(stripped) is None:
        raise _refusal(what, "an integer (ASCII digits, e.g. 8)", shown(text))
    if len(stripped.lstrip("+-")) > MAX_INTEGER_DIGITS:
        raise _refusal(what, f"an integer of at most {MAX_INTEGER_DIGITS} digits", shown(stripped))
    return int(stripped)


def as_float(value: object, what: str) -> float:
    """A number already parsed (TOML, JSON: possibly a huge int) as a finite float; UsageError otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise UsageError(f"{what}: expected a number, got {type(value).__name__}")
    try:
        number = float(value)
    except OverflowError:  # an int of hundreds of digits (str() of it may itself be refused)
        digits = int(value.bit_length() * math.log10(2)) + 1
        raise UsageError(f"{what}: an integer of about {digits} digits is too large for a number") from None
    if not math.isfinite(number):
        raise UsageError(f"{what}: expected a finite number, got {number!r}")
    return number


__all__ = ["MAX_INTEGER_DIGITS", "as_float", "is_number", "parse_integer", "parse_number", "shown"]
