"""Quantities with their units, as a fish description writes them: ``"0.2630 m"``, ``"117.00 cm^2"``.

A value is a string ``"<number> <unit>"``; the unit must be one of its kind's (``UNITS``)
and is converted to SI by one multiplication (``117.00 cm^2`` is ``117.00 * 1e-4`` m^2,
as the paper's Table II reads). A dimensionless coefficient is a bare number. Anything
else is a ``QuantityError`` saying what was expected: a bare number where a unit is
needed, a unit of another kind ("a unit in the wrong place": ``"2.2842 m"`` for a mass),
a unit this file does not know, text that is not a number.
"""

from __future__ import annotations

import math

#: Units of each kind of quantity and their factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "mass": {"kg": 1.0, "g": 1e-3},
    "area": {"m^2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6},
    "inertia": {"kg m^2": 1.0, "g cm^2": 1e-7},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "angular speed": {"rad/s": 1.0, "deg/s": math.pi / 180, "rpm": 2 * math.pi / 60},
    "torque": {"N m": 1.0},
    "power": {"W": 1.0},
    "rotational stiffness": {"N m/rad": 1.0},
    "bending stiffness": {"N m^2": 1.0},
    "density": {"kg/m^3": 1.0},
}
#: Which kind a unit belongs to, for the message about a unit in the wrong place.
KIND_OF = {unit: kind for kind, units in UNITS.items() for unit in units}


class QuantityError(ValueError):
    """A value that is not a quantity of the kind expected; the message says what was expected."""


def _example(kind: str) -> str:
    unit = next(iter(UNITS[kind]))
    return f"'1.5 {unit}'"


def quantity(value: object, kind: str) -> float:
    """The SI value of ``value``, a string "<number> <unit>" with a unit of ``kind`` (a key of UNITS)."""
    units = UNITS[kind]
    choices = ", ".join(units)
    if isinstance(value, bool) or not isinstance(value, str):
        if isinstance(value, int | float) and not isinstance(value, bool):
            raise QuantityError(f"expected a {kind} with its unit ({choices}), e.g. {_example(kind)}; got {value!r}")
        raise QuantityError(f"expected a {kind} as a string with its unit ({choices}); got {value!r}")
    number, _, unit = value.strip().partition(" ")
    unit = " ".join(unit.split())
    try:
        magnitude = float(number)
    except ValueError:
        if number in KIND_OF or value.strip() in KIND_OF:
            raise QuantityError(
                f"the number comes first, then the unit, e.g. {_example(kind)}; got {value!r}"
            ) from None
        raise QuantityError(f"expected '<number> <unit>' ({choices}), got {value!r}") from None
    if not math.isfinite(magnitude):
        raise QuantityError(f"must be finite, got {value!r}")
    if not unit:
        raise QuantityError(f"expected a {kind} with its unit ({choices}), e.g. {_example(kind)}; got {value!r}")
    if unit not in units:
        if unit in KIND_OF:
            raise QuantityError(f"{unit!r} is a unit of {KIND_OF[unit]}, in the place of a {kind} ({choices})")
        raise QuantityError(f"unknown unit {unit!r} for a {kind} (expected {choices})")
    factor = units[unit]
    return magnitude if factor == 1.0 else magnitude * factor


def number(value: object) -> float:
    """A dimensionless number: a bare TOML number (a string with a unit is refused)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        if isinstance(value, str):
            raise QuantityError(f"expected a bare number (dimensionless, no unit), got {value!r}")
        raise QuantityError(f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise QuantityError(f"must be finite, got {value!r}")
    return v
