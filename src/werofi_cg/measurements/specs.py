"""Synthetic experiments as specs: ``--experiment f=2,a=0.085,...`` and the ``paper`` preset."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields

from werofi_cg.errors import UsageError
from werofi_cg.keyvalues import key_values
from werofi_cg.measurements.dataset import ROLES
from werofi_cg.model import ranges
from werofi_cg.numbers import parse_number

#: Safe as a file name on every OS, and readable in a manifest.
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
DEFAULT_AMPLITUDE = 0.085  # the paper's runs' tail-tip amplitude (MODEL.md Sec. 5), a default of a run
DEFAULT_NOISE = 0.001
DEFAULT_RATE = 50.0
DEFAULT_DURATION = 30.0
DEFAULT_STEP = 1 / 300


def finite(name: str, value: object) -> float:
    # bool is an int: True as a frequency is a typo, not 1 Hz.
    if isinstance(value, bool):
        raise UsageError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise UsageError(f"{name} must be finite, got {value!r}")
    return v


def positive(name: str, value: object) -> float:
    v = finite(name, value)
    if v <= 0:
        raise UsageError(f"{name} must be a positive number, got {value!r}")
    return v


@dataclass(frozen=True)
class Spec:
    """One synthetic experiment.

    Parameters
    ----------
    name : str
        Unique within the set; also the CSV's name (``<name>.csv``), so letters, digits,
        ``.``, ``_`` and ``-`` only.
    f : float
        Swing frequency [Hz] (nu_1 = nu_2 = f).
    a : float
        Tail-tip amplitude [m] (gamma_i = gamma_ref_i * a / 0.085 m).
    b : float
        CPG offset b_1 = b_2 [rad]; non-zero turns.
    heading : float
        Initial heading Theta [rad].
    role : {"identify", "validate"}
        Whether the run is for identification or held out.
    duration : float or None
        Simulated time [s]; None takes the set's duration.

    Raises
    ------
    UsageError
        If a field is out of range; the message names it.
    """

    name: str
    f: float
    a: float = DEFAULT_AMPLITUDE
    b: float = 0.0
    heading: float = 0.0
    role: str = "identify"
    duration: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_RE.fullmatch(self.name):
            raise UsageError(
                f"experiment name {self.name!r}: expected 1-100 letters, digits, '.', '_' or '-', "
                "starting with a letter or digit (it becomes the CSV file name)"
            )
        label = f"experiment {self.name}"
        # MODEL.md Sec. 9: outside the accepted ranges the set could not be read back; refuse before simulating.
        object.__setattr__(self, "f", positive(f"{label}: f", self.f))
        ranges.check("frequency", self.f, f"{label}: f")
        object.__setattr__(self, "a", positive(f"{label}: a", self.a))
        ranges.check("amplitude", self.a, f"{label}: a")
        object.__setattr__(self, "b", finite(f"{label}: b", self.b))
        ranges.check("bias", self.b, f"{label}: b")
        object.__setattr__(self, "heading", finite(f"{label}: heading", self.heading))
        ranges.check("heading", self.heading, f"{label}: heading")
        if self.role not in ROLES:
            raise UsageError(f"{label}: role must be 'identify' or 'validate', got {self.role!r}")
        if self.duration is not None:
            object.__setattr__(self, "duration", positive(f"{label}: duration", self.duration))


SPEC_KEYS = tuple(f.name for f in fields(Spec))


def parse_spec(text: str) -> Spec:
    """An ``--experiment`` value, ``key=value`` pairs separated by commas, as a :class:`Spec`.

    Parameters
    ----------
    text : str
        E.g. ``"name=turn,f=2,b=0.47,role=validate"``. Keys: name, f (required), a, b,
        heading, role, duration. Without ``name`` the run is called ``f<f:.2f>``.

    Returns
    -------
    Spec

    Raises
    ------
    UsageError
        Unknown or repeated key, missing f, a value that is not a number, a bad role.
    """
    where = f"--experiment {text!r}"
    values = key_values(text, where, lambda key: key in SPEC_KEYS, ", ".join(SPEC_KEYS))
    if "f" not in values:
        raise UsageError(f"{where}: missing f (the swing frequency in Hz), e.g. f=2")
    kw: dict[str, object] = {}
    for key, value in values.items():
        if key in ("name", "role"):
            kw[key] = value
            continue
        kw[key] = parse_number(value, f"{where}: {key}")
    kw.setdefault("name", f"f{positive(f'{where}: f', kw['f']):.2f}")
    return Spec(**kw)  # type: ignore[arg-type]


def paper_preset() -> list[Spec]:
    """The paper's data set (MODEL.md Sec. 5), with headings spread around the circle.

    Nine straight identification runs ``f1.00`` ... ``f3.00`` (f = 1 + 0.25 k Hz,
    a = 0.085 m, heading k * 40 degrees for k = 0..8, so that a pool current is met from
    nine directions and shows as a heading-dependent drift), and two validation runs:
    ``turn`` (2 Hz, 0.085 m, b = 0.47 rad, heading 0) and ``f5.00a9`` (5 Hz, 0.09 m).

    Returns
    -------
    list of Spec
        In that order; durations are left to the set (None).
    """
    runs = [Spec(f"f{1 + 0.25 * k:.2f}", 1 + 0.25 * k, heading=math.radians(40.0 * k)) for k in range(9)]
    runs.append(Spec("turn", 2.0, b=0.47, role="validate"))
    runs.append(Spec("f5.00a9", 5.0, a=0.09, role="validate"))
    return runs


PRESETS = {"paper": paper_preset}


# --------------------------------------------------------------------------- checks
