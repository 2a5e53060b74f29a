"""Two rules every command line's options follow, applied by ``cli.common.Parser`` in one place.

- A number option (``type=float`` or ``type=int``) reads plain ASCII notation only, finite
  (werofi_cg.numbers): ``--rate 0_1``, ``--heading0 nan`` or ``--bootstrap ١٠٠`` are refused
  with the option's name, where ``float``/``int`` would take them.
- An option that holds one value is given once: ``--frequency 2 --frequency 3`` is refused
  (argparse keeps the last in silence; a repeated option is an edited command line whose
  old value was meant to go). Options meant to repeat use ``action="append"``.
"""

from __future__ import annotations

import argparse
from typing import Any

from werofi_cg.errors import UsageError
from werofi_cg.numbers import parse_integer, parse_number


def _typed(kind: type) -> Any:
    parse = parse_number if kind is float else parse_integer

    def read(text: str) -> float | int:
        try:
            return parse(text, "")
        except UsageError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None  # argparse prefixes "argument --name: "

    read.__name__ = kind.__name__
    return read


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(value) if isinstance(value, str) else str(value)


class _Once(argparse._StoreAction):
    """``store``, refusing a second occurrence of the option in one command line."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: Any, values: Any, option_string: Any = None):
        if getattr(self, "_namespace", None) is namespace:
            parser.error(f"{option_string} given twice ({_text(self._first)}, then {_text(values)}); give it once")
        self._namespace, self._first = namespace, values
        super().__call__(parser, namespace, values, option_string)


def strict(args: tuple[Any, ...], kwargs: dict[str, Any]) -> dict[str, Any]:
    """``add_argument`` keyword arguments with the two rules applied (see the module docstring)."""
    kwargs = dict(kwargs)
    if kwargs.get("type") in (float, int):
        kwargs["type"] = _typed(kwargs["type"])
    optional = any(str(a).startswith("-") for a in args)
    if optional and kwargs.get("action", "store") == "store" and kwargs.get("nargs") is None:
        kwargs["action"] = _Once
    return kwargs


__all__ = ["strict"]
