"""The fish as data: a planar serial chain of links, the joints between them, and the servos.

A chain is a head (link 0, carrying the world coordinates X, Y, Theta) followed
by links whose angle relative to the previous link is set by its joint:

* ``ArcJoint``: the link is the chord of an elastic arc of central angle
  ``beta`` (a prescribed input, bent by wires). Its chord makes half of the previous
  arc's angle plus half of its own with the previous chord (paper Eq. 6), and its
  length is ``arc_length * sinc(beta / 2)`` (Eq. 4-5). ``spine`` names its bending
  stiffness EI (Eq. 15), which loads the servos but never moves the fish.
* ``PassiveJoint``: a generalized coordinate with a torsion spring whose rest
  angle is half of the previous arc's central angle (the arc's end tangent), or 0
  after a rigid link.
* ``PrescribedJoint``: a servo-driven joint whose angle, relative to the previous
  link (its chord when that is an arc), is the servo's angle (serial multi-joint fish).

Servos turn by a command (``CpgDrive``: the gain times a CPG output A_i, with the
servo effects' lags and gains; ``SineDrive``; ``HoldDrive``: held still) and move
the joints either directly (a ``PrescribedJoint`` names its servo) or through a
``Wire``: a wire pair wound on the servo's reel runs along consecutive arcs, so the
sum of their central angles is the wire gain k = R_D / r times the reel angle (Eq. 2-3).

Geometry and masses are numbers baked into the generated code; everything a
user identifies or sweeps is a parameter (``parameters.py``), declared with the fish.
A fish is written as a description file (``fishes/*.toml``, read by ``fish.py``, whose
``WEROFI`` is the library fish, ``fishes/werofi.toml``, read on first use).
"""

from __future__ import annotations

from dataclasses import dataclass

from codegen.parameters import Param


@dataclass(frozen=True)
class ArcJoint:
    """Chord of an elastic arc whose central angle is the prescribed input ``beta``."""

    beta: str  # name of the prescribed input, e.g. "beta1"
    spine: str | None = None  # parameter name of the spine's bending stiffness EI [N m^2]


@dataclass(frozen=True)
class PassiveJoint:
    """A free joint angle with a torsion spring (stiffness parameter ``stiffness``)."""

    coordinate: str  # generalized coordinate name, e.g. "Phi"
    stiffness: str  # parameter name, e.g. "K_s"


@dataclass(frozen=True)
class PrescribedJoint:
    """A joint whose relative angle is the prescribed input ``angle``: the angle of servo ``servo``."""

    angle: str
    servo: str | None = None


Joint = ArcJoint | PassiveJoint | PrescribedJoint | None


@dataclass(frozen=True)
class Link:
    """One rigid link (or the chord of one elastic arc).

    ``length`` is the rigid length, or the arc length for an ``ArcJoint`` link.
    ``cm`` is the distance of the centre of mass from the link's start joint;
    ``None`` means the middle of the (possibly varying) chord.
    ``friction`` and ``drag`` name the parameters c_f,i and c_d,i of Eq. 19.
    ``inertia`` is the yaw inertia about the CM; ``None``: the box's (``yaw_inertia``).
    ``added_mass`` names its added-mass coefficient c_m,i (Eq. 18; one for all links in the paper).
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
    inertia: float | None = None  # kg m^2
    added_mass: str = "c_m"  # the parameter c_m,i of Eq. 18

    @property
    def yaw_inertia(self) -> float:
        """Yaw inertia about the CM: given, or m (len^2 + w^2) / 12 with the arc length (docs/model.md)."""
        if self.inertia is not None:
            return self.inertia
        return self.mass * (self.length**2 + self.width**2) / 12.0


@dataclass(frozen=True)
class CpgDrive:
    """The servo turns by ``gain`` (a parameter; None: 1) times CPG output A_``oscillator`` (1 or 2)."""

    oscillator: int
    gain: str | None = None


@dataclass(frozen=True)
class SineDrive:
    """The servo turns by amplitude sin(xi0 + phase) + bias, xi0 advancing at 2 pi nu1 from 0 [rad]."""

    amplitude: float
    phase: float
    bias: float


@dataclass(frozen=True)
class HoldDrive:
    """The servo holds ``angle`` [rad]: it carries a torque and does no work."""

    angle: float = 0.0


Drive = CpgDrive | SineDrive | HoldDrive


@dataclass(frozen=True)
class Servo:
    """A servo: its command and its limits (torque [N m], electrical power [W], speed [rad/s], angle [rad])."""

    name: str
    drive: Drive
    torque_limit: float
    power_limit: float
    speed_limit: float | None = None
    angle_limit: float | None = None


@dataclass(frozen=True)
class Wire:
    """A wire pair on ``servo``'s reel along the arcs ``spans`` (their inputs, in chain order): sum beta = k A."""

    name: str
    servo: str
    gain: str  # the parameter k = R_D / r
    spans: tuple[str, ...]


@dataclass(frozen=True)
class Chain:
    """A planar fish: ``links[0]`` is the head; the marker rides on the head.

    ``hydro``, ``drive``, ``marker``, ``spine`` are the fish's own parameters in their
    blocks of the parameter vector (``parameters.layout``); ``amplitude`` names what a
    tail-tip amplitude scales ("cpg": the CPG amplitudes gamma, else a drive gain's name).
    """

    name: str
    links: tuple[Link, ...]
    rho: float = 1000.0  # kg/m^3, water
    servos: tuple[Servo, ...] = ()
    wires: tuple[Wire, ...] = ()
    hydro: tuple[Param, ...] = ()
    drive: tuple[Param, ...] = ()
    marker: tuple[Param, ...] = ()
    spine: tuple[Param, ...] = ()
    stem: str = "werofi"  # file stem of the C; the symbol prefix is stem + "_"
    amplitude: str = "cpg"
    source: str = ""  # the description file, for messages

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
    def coordinates(self) -> tuple[str, ...]:
        """The generalized coordinates q: the head's X, Y, Theta, then every passive joint's."""
        return ("X", "Y", "Theta", *self.passive_coordinates)

    @property
    def has_sine(self) -> bool:
        return any(isinstance(s.drive, SineDrive) for s in self.servos)

    @property
    def parameters(self) -> tuple[Param, ...]:
        return self.hydro + self.drive + self.marker + self.spine

    @property
    def body_length(self) -> float:
        return sum(link.length for link in self.links)
