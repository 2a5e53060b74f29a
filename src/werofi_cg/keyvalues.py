"""``key=value,...`` option text (``--experiment``, ``--servo-loss``): one parser, one set of errors."""

from __future__ import annotations

from collections.abc import Callable

from werofi_cg.errors import UsageError


def key_values(text: str, where: str, known: Callable[[str], bool], keys: str) -> dict[str, str]:
    """The pairs of ``text`` in order, values unparsed; UsageError (prefixed ``where``) on a bad one.

    ``known`` says whether a key is accepted; ``keys`` lists them for the message. Refused: an
    item without ``=``, an empty key or value, an unknown key, a key given twice.
    """
    given: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not key or not value:
            raise UsageError(f"{where}: expected key=value pairs separated by commas, got {item.strip()!r}")
        if not known(key):
            raise UsageError(f"{where}: unknown key {key!r}; keys: {keys}")
        if key in given:
            raise UsageError(f"{where}: key {key!r} given twice")
        given[key] = value
    return given
