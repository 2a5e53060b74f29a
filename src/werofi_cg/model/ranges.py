"""The ranges of MODEL.md Sec. 9: what the fish does, and what the tool accepts.

One table, used by the data reader (``load_dataset``), ``simulate`` and anything
that picks defaults. Outside the accepted range a value is refused with a one-line
error naming the option, key or file; between the operating and the accepted
range it is used, and the check returns a warning sentence to show the user.

The rows for the CPG's other parameters (``alpha``, couplings, phases) are not in
MODEL.md; their accepted ranges are chosen here to catch typos and unit slips
(degrees for radians, 1e6 for 1.0) that would otherwise stall or blow up the
integration. They have no operating range, so they never warn.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

from werofi_cg.errors import UsageError
from werofi_cg.model import build

#: Beyond this many RK4 steps a run is refused (MODEL.md Sec. 9).
MAX_STEPS = 10**8
#: Arrays one simulation may allocate (fine-grid states plus output samples). Peak memory
#: is a few times this (copies for CasADi and NumPy), so 1 GiB keeps a run under ~4 GB.
MAX_BYTES = 2**30
STATE_BYTES = 14 * 8  # one 14-state float64 row

Fail = Callable[[str], Exception]


@dataclass(frozen=True)
class Range:
    """One row of the table: operating (warn outside) and accepted (refuse outside) intervals."""

    unit: str
    accepted: tuple[float, float]
    operating: tuple[float, float] | None  # None: no warning band
    note: str  # where the operating range comes from


RANGES: dict[str, Range] = {
    "frequency": Range("Hz", (0.1, 15.0), (1.0, 5.0), "the paper's experiments"),
    "amplitude": Range("m", (0.005, 0.2), (0.055, 0.09), "the paper's Amp-1..5"),
    "bias": Range("rad", (-math.pi / 2, math.pi / 2), (-0.5, 0.5), "the paper's turns"),
    # Distance of the marker from the head CM; the operating check is the head's rectangle.
    "marker_offset": Range("m", (0.0, 0.5), None, "within the head"),
    "duration": Range("s", (0.0, 3600.0), (10.0, 60.0), "the paper's runs"),
    # Not in MODEL.md: an initial heading is any angle, but beyond one turn either way it is
    # likely degrees, and beyond 1000 rad (159 turns) no tracker's angle: refused before
    # sin/cos lose their meaning (at 1e300 rad not one digit of them is left).
    "heading": Range("rad", (-1000.0, 1000.0), (-2 * math.pi, 2 * math.pi), "one turn either way; degrees?"),
    # Not in MODEL.md (see the module docstring).
    "alpha": Range("1/s", (1e-3, 1e3), None, ""),
    "coupling": Range("-", (-10.0, 10.0), None, ""),
    "phase": Range("rad", (-2 * math.pi, 2 * math.pi), None, ""),
}
#: Which row checks each CPG parameter of Table I (gamma via its equivalent amplitude).
CPG_ROWS = {
    "nu1": "frequency",
    "nu2": "frequency",
    "gamma1": "amplitude",
    "gamma2": "amplitude",
    "b1": "bias",
    "b2": "bias",
    "alpha": "alpha",
    "delta12": "coupling",
    "delta21": "coupling",
    "mu12": "phase",
    "mu21": "phase",
}


@functools.cache
def _amplitude_ref() -> tuple[float, tuple[float, float]]:
    # The manifest JSON only (no compiled library): the data reader needs it without gcc.
    amp = build.manifest()["amplitude"]
    return float(amp["a_ref"]), (float(amp["gamma_ref"][0]), float(amp["gamma_ref"][1]))


@functools.cache
def head() -> tuple[float, float, float]:
    """Head length, width and CM position along X_0 [m] (the manifest's link L0)."""
    l0 = build.manifest()["chain"]["links"][0]
    return float(l0["length"]), float(l0["width"]), float(l0["cm"])


def a_ref() -> float:
    """The reference tail-tip amplitude a_ref [m] of the manifest (MODEL.md Sec. 2)."""
    return _amplitude_ref()[0]


def equivalent_amplitude(gamma: float, which: int = 0) -> float:
    """The tail-tip amplitude a that CPG amplitude gamma_{which+1} stands for: gamma / gamma_ref * a_ref."""
    ref, gamma_ref = _amplitude_ref()
    return gamma / gamma_ref[which] * ref


def _span(lo: float, hi: float, unit: str, symmetric: bool) -> str:
    return f"|value| <= {hi:.4g} {unit}" if symmetric else f"{lo:.4g}-{hi:.4g} {unit}"


def _unit_hint(key: str, value: float) -> str:
    # A value 100x or 1000x too large that fits once divided is almost surely cm or mm.
    lo, hi = RANGES[key].accepted
    if RANGES[key].unit != "m" or abs(value) <= hi:
        return ""
    for factor, unit in ((100.0, "centimetres"), (1000.0, "millimetres")):
        if lo <= abs(value) / factor <= hi:
            return f"; looks like {unit}; expected metres"
    return ""


def check(key: str, value: float, name: str, fail: Fail = UsageError) -> str | None:
    """Check ``value`` against row ``key`` of RANGES.

    Parameters
    ----------
    key : str
        A row of RANGES ("frequency", "amplitude", "bias", "duration", ...).
    value : float
        The value, in the row's unit.
    name : str
        How the message names the value: an option (``--frequency``), a key, a parameter.
    fail : callable
        Builds the exception from the one-line message (UsageError for options and
        API arguments; the data reader passes one that builds a DataError).

    Returns
    -------
    str or None
        A warning sentence when the value is accepted but outside the operating range.

    Raises
    ------
    Exception
        ``fail(message)`` when the value is not finite or outside the accepted range.
    """
    row = RANGES[key]
    symmetric = row.accepted[0] == -row.accepted[1]
    if not math.isfinite(value):
        raise fail(f"{name} must be a finite number, got {value!r}")
    lo, hi = row.accepted
    if not lo <= value <= hi:
        span = _span(lo, hi, row.unit, symmetric)
        raise fail(f"{name} = {value:g} {row.unit} is outside the accepted range {span}{_unit_hint(key, value)}")
    if row.operating is None:
        return None
    olo, ohi = row.operating
    if olo <= value <= ohi:
        return None
    span = _span(olo, ohi, row.unit, symmetric)
    return (
        f"{name} = {value:g} {row.unit} is outside the operating range {span} ({row.note}); the model is extrapolated"
    )


def check_marker(marker: tuple[float, float], name: str, fail: Fail = UsageError) -> str | None:
    """Refuse a marker more than 0.5 m from the head CM; warn when it is outside the head."""
    length, width, cm = head()
    mx, my = float(marker[0]), float(marker[1])
    offset = math.hypot(mx - cm, my)
    check("marker_offset", offset, f"{name} = ({mx:g}, {my:g}) m: its distance from the head CM", fail)
    if 0.0 <= mx <= length and abs(my) <= width / 2:
        return None
    return (
        f"{name} = ({mx:g}, {my:g}) m lies outside the head ({length:g} x {width:g} m, "
        f"x in [0, {length:g}], |y| <= {width / 2:g} in the head frame); is it in metres, head frame?"
    )


def check_cpg(key: str, value: float, name: str, fail: Fail = UsageError) -> str | None:
    """Check one CPG parameter of Table I by name; gamma_i through its equivalent amplitude."""
    row = CPG_ROWS.get(key)
    if row is None:
        return None
    if key == "alpha" and value <= 0:
        raise fail(
            f"{name} = {value:g}: with alpha <= 0 the CPG's amplitude never grows (the CPG never starts); "
            "expected alpha > 0"
        )
    if row == "amplitude":
        which = 0 if key == "gamma1" else 1
        if not math.isfinite(value):
            raise fail(f"{name} must be a finite number, got {value!r}")
        a = equivalent_amplitude(value, which)
        return check("amplitude", a, f"{name} = {value:g} rad (equivalent tail-tip amplitude)", fail)
    return check(row, value, name, fail)


def check_steps(duration: float, step: float, name: str, fail: Fail = UsageError) -> int:
    """The number of RK4 steps for ``duration`` at ``step``; refused above MAX_STEPS."""
    n_steps = int(math.ceil(duration / step - 1e-9))
    if n_steps > MAX_STEPS:
        raise fail(
            f"{name}: {duration:g} s at step {step:g} s needs {n_steps:.3g} RK4 steps; "
            f"at most {MAX_STEPS:.0e} are accepted (use a larger step or a shorter run)"
        )
    return n_steps


#: A run's measures (steady speed, servo power over the last whole cycle) need one whole CPG
#: cycle; the phase runs a little behind nu t while the CPG starts, hence the margin.
MIN_CYCLES = 1.1


def check_cycles(duration: float, frequency: float, name: str, fail: Fail = UsageError) -> None:
    """Refuse a run shorter than MIN_CYCLES tail beats: nothing of it can be measured."""
    if duration * frequency < MIN_CYCLES:
        raise fail(
            f"{name} = {duration:g} s is {duration * frequency:.3g} tail beats at {frequency:g} Hz; the steady "
            f"speed and the servo measures need a whole one: at least {MIN_CYCLES / frequency:.3g} s"
        )


def check_rate(rate: float, duration: float, frequency: float, name: str, fail: Fail = UsageError) -> str | None:
    """An output rate over ``duration``: refused below 2 samples, warned below 2 per tail beat (it aliases)."""
    samples = math.floor(duration * rate) + 1 if math.isfinite(duration * rate) else math.inf
    if samples < 2:
        raise fail(
            f"{name} = {rate:g} Hz over {duration:g} s gives {samples} sample; a track needs at least 2 "
            "(raise the rate or the duration)"
        )
    if rate < 2 * frequency:
        return (
            f"{name} = {rate:g} Hz samples the {frequency:g} Hz tail beat fewer than twice a cycle: "
            "the track aliases it (the steady speed is measured on the RK4 grid, not at this rate)"
        )
    return None


def check_memory(n_steps: int, n_samples: int, name: str, fail: Fail = UsageError) -> None:
    """Refuse a run whose state arrays (fine grid and output samples) exceed MAX_BYTES."""
    need = (n_steps + 1 + n_samples) * STATE_BYTES
    if need > MAX_BYTES:
        raise fail(
            f"{name}: {n_steps + 1:.3g} fine-grid states and {n_samples:.3g} output samples x 14 x 8 bytes "
            f"need {need / 2**30:.3g} GiB; at most {MAX_BYTES / 2**30:g} GiB are accepted "
            "(use a larger step, a lower rate or a shorter run)"
        )
