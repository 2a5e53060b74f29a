"""The tables of a fish description being read: one-line errors naming file and key, unknown keys refused.

``Table`` reads one TOML table (each key once; ``done`` refuses the rest), ``Names`` holds
every name of the fish in one namespace (a name used twice is refused wherever it is), and
the parsers turn a value into what it must be (units.py for quantities).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable

from codegen.parameters import CPG, CPG_STATE, SINE_STATE
from codegen.units import QuantityError, quantity

IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


class FishError(ValueError):
    """A fish description that cannot be used; the message is one line naming the file and the key."""


class Table:
    """One TOML table being read: each key taken once, the rest refused as unknown (``done``)."""

    def __init__(self, path: str, where: str, data: object) -> None:
        self.path, self.where = path, where
        if not isinstance(data, dict):
            self.fail(f"expected a table, got {type(data).__name__}")
        self.data: dict = data
        self.seen: set[str] = set()

    def fail(self, message: str, key: str | None = None) -> None:
        at = f"{self.where}: {key}" if key and self.where else (key or self.where)
        raise FishError(f"{self.path}: {at}: {message}" if at else f"{self.path}: {message}")

    def take(self, key: str, parse: Callable[[object], object], default: object = ..., required: str = "") -> object:
        """The value of ``key`` through ``parse``; ``default`` when absent (none given: the key is required)."""
        self.seen.add(key)
        if key not in self.data:
            if default is ...:
                close = difflib.get_close_matches(key, [k for k in self.data if k not in self.seen], 1)
                hint = f"; is {close[0]!r} it, misspelt?" if close else ""
                self.fail(f"missing{' (' + required + ')' if required else ''}{hint}", key)
            return default
        try:
            return parse(self.data[key])
        except (QuantityError, ValueError, TypeError) as exc:
            self.fail(" ".join(str(exc).split()), key)

    def done(self) -> None:
        """Refuse a key nothing took (a misspelt one, or one of another kind of entry)."""
        unknown = [k for k in self.data if k not in self.seen]
        if unknown:
            self.fail(f"unknown key (known here: {', '.join(sorted(self.seen))})", unknown[0])


class Names:
    """Every name of the fish in one namespace: a name used twice is refused wherever it is."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.owner: dict[str, str] = {q.name: "a CPG parameter" for q in CPG}
        self.owner |= {s: "a state of the model" for s in (*CPG_STATE, *SINE_STATE, "X", "Y", "Theta")}
        self.owner |= {f"d{s}": "a state of the model" for s in ("X", "Y", "Theta")}
        self.owner |= {n: "the marker's parameter" for n in ("marker_x", "marker_y")}

    def add(self, table: Table, key: str, name: str, state: bool = False) -> str:
        """Claim ``name`` (and, for a ``state``, its rate ``d<name>``) for ``table``'s ``key``."""
        for n in (name, f"d{name}") if state else (name,):
            if n in self.owner:
                table.fail(f"the name {n!r} is used twice (also {self.owner[n]})", key)
        kind = table.where.split(" ")[0] or "top-level"
        for n in (name, f"d{name}") if state else (name,):
            self.owner[n] = f"a {kind}'s {key}" if n == name else f"the rate of a {kind}'s {key}"
        return name


def array(path: str, doc: dict, key: str, required: bool = True) -> list[Table]:
    """The entries of ``[[key]]`` as Tables labelled by their names."""
    items = doc.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise FishError(f"{path}: {key}: expected an array of tables, [[{key}]]")
    if required and not items:
        raise FishError(f"{path}: [[{key}]]: missing (at least one is needed)")
    return [
        Table(path, f"{key} {item['name']!r}" if isinstance(item.get("name"), str) else f"{key} #{k + 1}", item)
        for k, item in enumerate(items)
    ]


def one_line_text(v: object) -> str:
    if not isinstance(v, str) or not v.strip() or "\n" in v or "\r" in v:
        raise ValueError(f"expected a one-line string, got {v!r}")
    return v


def ident(v: object) -> str:
    if not isinstance(v, str) or not IDENT.fullmatch(v):
        raise ValueError(f"expected a name (letters, digits, _; a letter first), got {v!r}")
    return v


def positive(kind: str) -> Callable[[object], float]:
    """A quantity of ``kind`` that must be > 0."""

    def parse(v: object) -> float:
        x = quantity(v, kind)
        if x <= 0:
            raise ValueError(f"must be positive, got {v!r}")
        return x

    return parse


def nonnegative(parse: Callable[[object], float]) -> Callable[[object], float]:
    """``parse``, then refuse a value below 0."""

    def check(v: object) -> float:
        x = parse(v)
        if x < 0:
            raise ValueError(f"must be >= 0, got {v!r}")
        return x

    return check


def one_of(choices: tuple[str, ...], what: str) -> Callable[[object], str]:
    def parse(v: object) -> str:
        if not isinstance(v, str) or v not in choices:
            raise ValueError(f"{v!r} is not a {what} (expected one of {', '.join(choices)})")
        return v

    return parse


def known(names: set[str], what: str) -> Callable[[object], str]:
    """A reference to one of ``names`` (declared elsewhere in the file)."""

    def parse(v: object) -> str:
        if not isinstance(v, str) or v not in names:
            listed = ", ".join(sorted(names)) or "none declared"
            raise ValueError(f"{v!r} is not a declared {what} ({listed})")
        return v

    return parse
