"""Every parameter of the generated model: name, unit, default, bounds (the one place).

The parameter vector ``p`` of every generated function is ``vectors.layout()`` in order:
the fish's identified parameters (for WE-Rofi the paper's eight hydrodynamic ones,
docs/model.md, Hydrodynamics), then the parameters of the library's first effects
(``effects.FIRST``), then the CPG (Table I), the fish's drive gains (WE-Rofi's wire
ratios), the marker offset, the spine's bending stiffness (it loads the servos but never
moves q, so only the ``servo`` function reads it), the parameters of every library effect
added since (``effects.APPENDED``, in the order they joined: ``tau_s`` of servo_bandwidth
is p[32] of WE-Rofi), and last the parameters of a user's own effects
(``effects.parameter_layout``). A fish's own blocks (identified, drive, marker, spine)
are declared in its description file (``fish.py``); the CPG's and the effects' are the
same for every fish, and the bounds of an identified parameter follow its kind (``KINDS``).
The vector is an ABI: whatever the library gains is appended at the end of its
block, so it moves no library index that a user's code or data hold (only a user's
own parameters, which always follow the library's, move). The spine went there
first, after the marker; a new library effect goes after the spine.
``__main__.py`` writes this table into the manifest; the runtime reads it from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

INF = math.inf


@dataclass(frozen=True)
class Param:
    """One model parameter.

    ``lower``/``upper`` bound the identification; ``minimum`` is what a simulation
    accepts (physical coefficients are >= 0); ``start`` is the identification's
    start value (MODEL.md Sec. 4) and ``default`` the simulation default.
    """

    name: str
    unit: str
    default: float
    description: str
    group: str
    lower: float = -INF
    upper: float = INF
    start: float | None = None
    minimum: float = -INF
    typical: float | None = None  # a physically plausible "on" value (effects), for diagnosis

    def as_dict(self) -> dict[str, object]:
        def num(v: float | None) -> float | str | None:
            return None if v is None else (repr(v) if math.isinf(v) else v)

        return {
            "name": self.name,
            "unit": self.unit,
            "default": self.default,
            "description": self.description,
            "group": self.group,
            "lower": num(self.lower),
            "upper": num(self.upper),
            "start": num(self.start),
            "minimum": num(self.minimum),
            "typical": num(self.typical),
        }


#: The identified parameters' bounds and starts by kind (docs/model.md, Hydrodynamics): a fish's
#: coefficients (its description file's ``[[coefficient]]``) take these unless they give their own.
KINDS: dict[str, dict[str, object]] = {
    "added_mass": {"unit": "-", "lower": 0.01, "upper": 10.0, "start": 0.1},
    "friction": {"unit": "-", "lower": 0.01, "upper": 1.0, "start": 0.1},
    "drag": {"unit": "-", "lower": 0.01, "upper": 10.0, "start": 1.28},
    "stiffness": {"unit": "N m/rad", "lower": 0.01, "upper": 5.0, "start": 1.0},
}


def hydro_param(
    name: str,
    kind: str,
    default: float,
    what: str,
    lower: float | None = None,
    upper: float | None = None,
    start: float | None = None,
) -> Param:
    """An identified parameter of ``kind`` (KINDS), >= 0 in a simulation."""
    k = KINDS[kind]
    lo = k["lower"] if lower is None else lower
    hi = k["upper"] if upper is None else upper
    return Param(name, str(k["unit"]), default, what, "hydro", lo, hi, k["start"] if start is None else start, 0.0)


def drive_param(name: str, default: float, what: str) -> Param:
    """A drive gain (a wire ratio R_D / r, or a servo's command gain), >= 0."""
    return Param(name, "-", default, what, "drive", minimum=0.0)


def marker_params(x: float, y: float, what: tuple[str, str]) -> tuple[Param, Param]:
    """The marker's coordinates in the head frame C0 (the assumption marker_offset)."""
    return Param("marker_x", "m", x, what[0], "marker"), Param("marker_y", "m", y, what[1], "marker")


def spine_param(name: str, default: float, what: str) -> Param:
    """An elastic arc's bending stiffness EI (Eq. 15): it loads the servos, never moves q."""
    return Param(name, "N m^2", default, what, "spine", minimum=0.0)


def _cpg(name: str, default: float, unit: str, what: str, minimum: float = -INF) -> Param:
    return Param(name, unit, default, what, "cpg", minimum=minimum)


#: Table I at the default swing frequency 2 Hz; b = 0 swims straight.
CPG = (
    _cpg("nu1", 2.0, "Hz", "oscillator 1 frequency", 0.0),
    _cpg("nu2", 2.0, "Hz", "oscillator 2 frequency", 0.0),
    _cpg("delta12", -0.41, "-", "coupling weight 1<-2"),
    _cpg("delta21", 0.64, "-", "coupling weight 2<-1"),
    _cpg("mu12", 1.76, "rad", "coupling phase 1<-2"),
    _cpg("mu21", 1.06, "rad", "coupling phase 2<-1"),
    _cpg("gamma1", 0.66, "rad", "oscillator 1 target amplitude (0.66 at a = 8.5 cm)", 0.0),
    _cpg("gamma2", 0.57, "rad", "oscillator 2 target amplitude (0.57 at a = 8.5 cm)", 0.0),
    _cpg("alpha", 20.0, "-", "amplitude convergence rate, both oscillators", 0.0),
    _cpg("b1", 0.0, "rad", "oscillator 1 offset (turning bias)"),
    _cpg("b2", 0.0, "rad", "oscillator 2 offset (turning bias)"),
)

#: The reference amplitude behind Table I's gamma: gamma_i = gamma_ref_i * a / A_REF.
A_REF = 0.085
GAMMA_REF = (0.66, 0.57)
#: The CPG's state, after the mechanical one: phases, amplitudes and their rates (Eq. 1).
CPG_STATE = ("xi1", "xi2", "chi1", "chi2", "dchi1", "dchi2")
#: The clock of sine-driven servos (chain.SineDrive), last: present only in a fish that has one.
SINE_STATE = ("xi0",)
