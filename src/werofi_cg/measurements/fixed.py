"""Parameters held by the data set (docs/data.md): the manifest's ``[fixed]`` table and ``fixed_reason``.

Data that cannot determine some parameters (a few steady points cannot determine eight
hydrodynamic coefficients) may hold them at stated values, with the reason, which every
report repeats. A command line's ``--free`` or ``--fix`` overrides an entry (the fit's
business, not the reader's).

What may be held: any model parameter but the gait's own CPG settings (frequency, amplitude,
bias and the controller constants are set per experiment, per row or in ``[defaults]``), at a
value the model accepts (>= its minimum). The marker is the data set's ``marker`` key; holding
``marker_x`` or ``marker_y`` beside it would say the same thing twice, so that is refused.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.manifest import describe
from werofi_cg.model import build

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*", re.ASCII)


@dataclass(frozen=True)
class Fixed:
    """The parameters a data set holds, in manifest order, and why (None when it holds none)."""

    values: tuple[tuple[str, float], ...] = ()
    reason: str | None = None

    def as_dict(self) -> dict[str, float]:
        return dict(self.values)

    def __bool__(self) -> bool:
        return bool(self.values)


def _finite(value: Any) -> float | None:
    # TOML booleans are ints and TOML ints are unbounded: true is no number, 10**400 no float.
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def library_parameters() -> dict[str, tuple[str, float]]:
    """Name -> (group, minimum) of the library model's parameter table (the manifest JSON, no gcc)."""
    return {row["name"]: (row["group"], float(row["minimum"])) for row in build.manifest()["parameters"]}


def parse_fixed(
    doc: Mapping[str, Any], manifest: str, parameters: Mapping[str, tuple[str, float]] | None = None
) -> Fixed:
    """The ``[fixed]`` table and ``fixed_reason`` of a manifest's TOML document, checked.

    Parameters
    ----------
    doc : the whole TOML document.
    manifest : the manifest's name in messages.
    parameters : name -> (group, minimum) of the model the data set is for; default the library's
        (``library_parameters``). A model with effects of its own passes its table.

    Raises
    ------
    DataError
        An unknown or gait parameter, a value that is not a finite number >= the minimum,
        a missing or empty ``fixed_reason``, or a reason without a ``[fixed]`` table.
    """
    table, reason = doc.get("fixed"), doc.get("fixed_reason")
    if table is None:
        if reason is not None:
            raise DataError(manifest, "key 'fixed_reason'", "given without a [fixed] table; expected both or neither")
        return Fixed()
    if not isinstance(table, dict) or not table:
        raise DataError(
            manifest, "key 'fixed'", f"expected a [fixed] table of parameter = value, got {describe(table)}"
        )
    if not isinstance(reason, str) or not reason.strip():
        found = "nothing" if reason is None else describe(reason)
        raise DataError(
            manifest, "key 'fixed_reason'", f"expected a sentence saying why [fixed] holds its parameters, got {found}"
        )
    known = library_parameters() if parameters is None else parameters
    holdable = [n for n, (group, _) in known.items() if group != "cpg"]
    values = []
    for name, value in table.items():
        where = f"[fixed] key {name!r}"
        if not _NAME.fullmatch(name) or name not in known:
            raise DataError(manifest, where, f"unknown parameter; expected one of: {', '.join(holdable)}")
        group, minimum = known[name]
        if group == "cpg":
            raise DataError(manifest, where, "a CPG setting of the gait; set it per experiment or in [defaults]")
        if name in ("marker_x", "marker_y") and "marker" in doc.get("defaults", {}):
            raise DataError(manifest, where, "the marker is also set by [defaults] key 'marker'; expected one of them")
        number = _finite(value)
        if number is None:
            shown = describe(value) if not isinstance(value, int) else "an integer beyond a float's range"
            raise DataError(manifest, where, f"expected a finite number, got {shown}")
        if number < minimum:
            raise DataError(manifest, where, f"expected a number >= {minimum:g}, got {number:g}")
        values.append((name, number))
    return Fixed(tuple(values), reason.strip())


__all__ = ["Fixed", "library_parameters", "parse_fixed"]
