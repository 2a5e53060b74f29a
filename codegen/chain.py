"""The fish as data: a planar serial chain of links and the joints between them.

A chain is a head (link 0, carrying the world coordinates X, Y, Theta) followed
by links whose angle relative to the previous link is set by its joint:

* ``ArcJoint``: the link is the chord of an elastic arc of central angle
  ``beta`` (a prescribed input). Its chord makes half of the previous arc's
  angle plus half of its own with the previous chord (paper Eq. 6), and its
  length is ``arc_length * sinc(beta / 2)`` (Eq. 4-5).
* ``PassiveJoint``: a generalized coordinate with a torsion spring whose rest
  angle is half of the previous arc's central angle (the arc's end tangent).
* ``PrescribedJoint``: a servo-driven joint whose angle is a prescribed input
  (for serial multi-joint fish).

Geometry and masses are numbers baked into the generated code; everything a
user identifies or sweeps is a parameter (``parameters.py``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ArcJoint:
    """Chord of an elastic arc whose central angle is the prescribed input ``beta``."""

    beta: str  # name of the prescribed input, e.g. "beta1"


@dataclass(frozen=True)
class PassiveJoint:
    """A free joint angle with a torsion spring (stiffness parameter ``stiffness``)."""

    coordinate: str  # generalized coordinate name, e.g. "Phi"
    stiffness: str  # parameter name, e.g. "K_s"


@dataclass(frozen=True)
class PrescribedJoint:
    """A joint whose relative angle is the prescribed input ``angle``."""

    angle: str


Joint = ArcJoint | PassiveJoint | PrescribedJoint | None


@dataclass(frozen=True)
class Link:
    """One rigid link (or the chord of one elastic arc).

    ``length`` is the rigid length, or the arc length for an ``ArcJoint`` link.
    ``cm`` is the distance of the centre of mass from the link's start joint;
    ``None`` means the middle of the (possibly varying) chord.
    ``friction`` and ``drag`` name the parameters c_f,i and c_d,i of Eq. 19.
    """

    name: str
    mass: float  # kg
    length: float  # m
    width: float  # m, only for the yaw inertia
    cm: float | None  # m from the start joint
    area_x: float  # m^2, S_x,i
    area_y: float  # m^2, S_y,i
    friction: str
    drag: str
    joint: Joint = None

    @property
    def yaw_inertia(self) -> float:
        """Yaw inertia about the CM, m (len^2 + w^2) / 12 with the arc length (MODEL.md Sec. 1)."""
        return self.mass * (self.length**2 + self.width**2) / 12.0


@dataclass(frozen=True)
class Chain:
    """A planar fish: ``links[0]`` is the head; the marker rides on the head."""

    name: str
    links: tuple[Link, ...]
    rho: float = 1000.0  # kg/m^3, water

    @property
    def prescribed_inputs(self) -> tuple[str, ...]:
        out = []
        for link in self.links:
            if isinstance(link.joint, ArcJoint):
                out.append(link.joint.beta)
            elif isinstance(link.joint, PrescribedJoint):
                out.append(link.joint.angle)
        return tuple(out)

    @property
    def passive_coordinates(self) -> tuple[str, ...]:
        return tuple(lk.joint.coordinate for lk in self.links if isinstance(lk.joint, PassiveJoint))

    @property
    def body_length(self) -> float:
        return sum(link.length for link in self.links)


CM2 = 1e-4  # Table II areas are in cm^2

#: WE-Rofi, MODEL.md Sec. 1 / paper Table II (masses from Table II: 2.460 kg in all).
WEROFI = Chain(
    name="WE-Rofi",
    links=(
        Link("L0", 2.2842, 0.2630, 0.0900, 0.1315, 117.00 * CM2, 342.00 * CM2, "c_f0", "c_d0"),
        Link("L1", 0.0750, 0.0800, 0.0640, None, 53.76 * CM2, 67.20 * CM2, "c_f12", "c_d12", ArcJoint("beta1")),
        Link("L2", 0.0393, 0.0800, 0.0420, None, 22.68 * CM2, 43.20 * CM2, "c_f12", "c_d12", ArcJoint("beta2")),
        Link(
            "L3", 0.0615, 0.1355, 0.0320, 0.0677, 12.80 * CM2, 53.40 * CM2, "c_f3", "c_d3", PassiveJoint("Phi", "K_s")
        ),
    ),
)
