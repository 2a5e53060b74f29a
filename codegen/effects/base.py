"""What an effect is: a small frozen object that adds symbolic terms to the model.

An effect has a ``name``, a docstring of its physics, its ``parameters`` (each off
at 0) and one method, ``terms(ctx)``, returning the ``Terms`` it adds. The
context ``ctx`` (``codegen.context.Context``) offers the symbols an effect may use:

    ctx.p[name]             any parameter symbol (its own included)
    ctx.links[i].w          head-frame velocity of CM_i (2-vector)
    ctx.links[i].a          head-frame acceleration of CM_i, linear in the unknowns
    ctx.links[i].cos_psi, .sin_psi  orientation of link i relative to the head
    ctx.links[i].v_rel      link-frame velocity of CM_i relative to the water
    ctx.links[i].to_link(v) head-frame vector -> link frame C_i
    ctx.rate[name]          time derivative of a coordinate or input ("Theta", "Phi", "beta2")
    ctx.rest_rate[name]     rate of a passive joint's spring rest angle
    ctx.nu                  oscillator frequencies (for phase lags and reel gains)
    ctx.amplitude           the CPG amplitudes chi_i (for a reel gain or lag that depends on
                            the commanded amplitude, a describing function)
    ctx.rho                 water density
    ctx.water_head          the water's velocity (current) in the head frame

Loads may depend on accelerations (linearly): they then enter the mass matrix,
as added mass does.

A servo effect shapes the reel angle instead. The CPG commands
A_i = chi_i cos(xi_i) + b_i = chi_i Re(e^{j xi_i}) + b_i; the reel turns by

    phi_Di = chi_i Re(N_i e^{j (xi_i - L_i)}) + b_i,

a quasi-steady (describing-function) servo, the bias passing unchanged: N_i is the
product of every effect's ``reel_gain`` (1 without one), L_i the sum of their
``reel_phase_lag`` (0). A gain is real, or complex as the pair (Re N, Im N), a
describing function's in-phase and quadrature gains: gain g with lag L is g, or
(g cos L, -g sin L) with no lag. Give whichever is cheaper to evaluate: servo_bandwidth's
first-order lag 1/(1 + j w tau_s) is rational as a complex gain, where its magnitude and
phase need a square root and an arctangent in every step. N_i and L_i may depend on the
parameters (the frequencies ``ctx.nu`` among them) and on the amplitudes
``ctx.amplitude`` only, so that the reel's rate and acceleration follow exactly by the
chain rule through the CPG (codegen/cpg.py).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar, Literal

import sympy as sp

from codegen.context import Context
from codegen.parameters import Param


@dataclass(frozen=True)
class LinkForce:
    """A force at CM of ``link``, components in the link frame C_i or the head frame."""

    link: int
    force: tuple[sp.Expr, sp.Expr]
    frame: Literal["link", "head"] = "link"


@dataclass(frozen=True)
class LinkMoment:
    """A moment about +Z on ``link``."""

    link: int
    moment: sp.Expr


@dataclass(frozen=True)
class GeneralizedForce:
    """A generalized force on coordinate ``coordinate`` ("Theta" or a passive joint)."""

    coordinate: str
    value: sp.Expr


Load = LinkForce | LinkMoment | GeneralizedForce


@dataclass(frozen=True)
class Terms:
    """What one effect adds. Empty fields add nothing.

    ``current``: world-frame velocity of the water (drag and any load using
    ``v_rel`` see it; added mass does not). ``reel_phase_lag``: one phase lag per
    oscillator subtracted from xi_i in the reel angle; ``reel_gain``: one factor per
    oscillator on the reel's oscillation (not on the bias), real or a pair (Re, Im) of a
    complex gain (see the module docstring). Lags of several effects add, gains multiply;
    both may depend on parameters and ``ctx.amplitude`` only.
    """

    loads: tuple[Load, ...] = ()
    current: tuple[sp.Expr, sp.Expr] | None = None
    reel_phase_lag: tuple[sp.Expr, ...] | None = None
    reel_gain: tuple[sp.Expr | tuple[sp.Expr, sp.Expr], ...] | None = None


@dataclass(frozen=True)
class Effect(abc.ABC):
    """Base class: subclass it in one file under ``codegen/effects/``."""

    name: ClassVar[str]
    parameters: ClassVar[tuple[Param, ...]]
    #: What data would reveal the effect when speed tracks cannot (for the diagnosis report).
    reveal: ClassVar[str] = "other frequencies, amplitudes and headings"

    @abc.abstractmethod
    def terms(self, ctx: Context) -> Terms:
        """The symbolic terms this effect adds to the model."""


def effect_param(
    name: str, unit: str, upper: float, description: str, typical: float, lower: float = 0.0, minimum: float = 0.0
) -> Param:
    """An effect parameter: default 0 (off), identification start 0, ``typical`` a plausible value."""
    return Param(name, unit, 0.0, description, "effect", lower, upper, 0.0, minimum, typical)
