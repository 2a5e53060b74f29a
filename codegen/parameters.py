"""Every parameter of the generated model: name, unit, default, bounds (the one place).

The parameter vector ``p`` of every generated function is ``layout()`` in order:
the paper's eight identified hydrodynamic parameters (MODEL.md Sec. 4), then the
parameters of the library's first effects (``effects.FIRST``), then the CPG (Table I),
the wire ratios, the marker offset, the spine's bending stiffness (MODEL.md Sec. 6:
it loads the servos but never moves q, so only the ``servo`` function reads it),
the parameters of every library effect added since (``effects.APPENDED``, in the
order they joined: ``tau_s`` of servo_bandwidth is p[32]), and last the parameters
of a user's own effects (``effects.parameter_layout``).
The vector is an ABI: whatever the library gains is appended at the end of its
block, so it moves no library index that a user's code or data hold (only a user's
own parameters, which always follow the library's, move). The spine went there
first, after the marker; a new library effect goes after the spine.
``emit.py`` writes this table into ``generated/manifest.json``; the runtime reads
it from there.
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


def _hydro(name: str, default: float, lo: float, hi: float, start: float, unit: str, what: str) -> Param:
    return Param(name, unit, default, what, "hydro", lo, hi, start, 0.0)


#: MODEL.md Sec. 4: bounds and starts of the identification; defaults are the paper's Table III.
HYDRO = (
    _hydro("c_m", 0.0100, 0.01, 10.0, 0.1, "-", "added-mass coefficient, all links"),
    _hydro("c_f0", 0.0123, 0.01, 1.0, 0.1, "-", "axial friction coefficient, head"),
    _hydro("c_f12", 0.5949, 0.01, 1.0, 0.1, "-", "axial friction coefficient, tail links L1, L2"),
    _hydro("c_f3", 1.0000, 0.01, 1.0, 0.1, "-", "axial friction coefficient, caudal fin"),
    _hydro("c_d0", 2.1413, 0.01, 10.0, 1.28, "-", "lateral drag coefficient, head"),
    _hydro("c_d12", 10.00, 0.01, 10.0, 1.28, "-", "lateral drag coefficient, tail links L1, L2"),
    _hydro("c_d3", 0.7232, 0.01, 10.0, 1.28, "-", "lateral drag coefficient, caudal fin"),
    _hydro("K_s", 1.5867, 0.01, 5.0, 1.0, "N m/rad", "PF-joint torsion spring"),
)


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

DRIVE = (
    Param("k1", "-", 0.67, "wire ratio R_D1 / r_1", "drive", minimum=0.0),
    Param("k2", "-", 0.67, "wire ratio R_D2 / r_2", "drive", minimum=0.0),
)

MARKER = (
    Param("marker_x", "m", 0.1315, "tracked point in the head frame C0, along X_0", "marker"),
    Param("marker_y", "m", 0.0, "tracked point in the head frame C0, along Y_0", "marker"),
)

#: MODEL.md Sec. 6 (Eq. 15): E_i = 1/2 (EI_i / lh_i) beta_i^2, one per elastic arc, in chain order.
#: An assumption: the paper gives no spine thickness; 0.05 N m^2 is MODEL.md's default.
SPINE = (
    Param(
        "EI_1", "N m^2", 0.05, "bending stiffness of spine arc 1 (assumed: the paper gives none)", "spine", minimum=0.0
    ),
    Param(
        "EI_2", "N m^2", 0.05, "bending stiffness of spine arc 2 (assumed: the paper gives none)", "spine", minimum=0.0
    ),
)

#: The reference amplitude behind Table I's gamma: gamma_i = gamma_ref_i * a / A_REF.
A_REF = 0.085
GAMMA_REF = (0.66, 0.57)


def layout(
    effect_params: tuple[Param, ...], appended_params: tuple[Param, ...] = (), user_params: tuple[Param, ...] = ()
) -> tuple[Param, ...]:
    """The full parameter vector in order.

    ``effect_params``: the parameters of the library's first effects (between the
    hydrodynamics and the CPG); ``appended_params``: those of the library effects added
    since, after the spine; ``user_params``: a user's effects', last. The vector is an
    ABI: nothing added later moves an index that existed before.
    """
    params = HYDRO + effect_params + CPG + DRIVE + MARKER + SPINE + appended_params + user_params
    names = [p.name for p in params]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameter names defined twice: {', '.join(dup)}")
    return params


#: The state vector of every generated function, in order.
STATE = ("X", "Y", "Theta", "Phi", "dX", "dY", "dTheta", "dPhi", "xi1", "xi2", "chi1", "chi2", "dchi1", "dchi2")
