"""sinc and its first two derivatives, smooth and accurate at 0 (chord lengths, Eq. 4-5).

beta = 0, a straight tail, is the most common state, so the chord length
l = l_hat sinc(beta/2) must not divide by beta there. In SymPy these are opaque
functions ``sinc0, sinc1, sinc2`` (sinc and its derivatives); in CasADi they
are a Taylor series for |x| < X_SERIES and the closed forms beyond, the
closed forms' denominators guarded so that no branch produces inf or NaN
(CasADi evaluates both branches of ``if_else``, and so does AD).
"""

from __future__ import annotations

import math

import casadi as ca
import sympy as sp


class sinc0(sp.Function):  # noqa: N801 - SymPy function names are lower case
    """sin(x)/x."""

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return sinc1(self.args[0])


class sinc1(sp.Function):  # noqa: N801
    """d/dx sin(x)/x = (x cos x - sin x)/x^2."""

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return sinc2(self.args[0])


class sinc2(sp.Function):  # noqa: N801
    """d2/dx2 sin(x)/x = -sin x/x - 2 cos x/x^2 + 2 sin x/x^3."""


#: Below this |x| the series is used: 6 terms leave a truncation error under 1e-17 there,
#: and above it the closed forms lose at most ~3.5 digits to cancellation (sinc2 at 0.05).
X_SERIES = 0.05
_TERMS = 6


def _series(x: ca.SX, deriv: int) -> ca.SX:
    # sinc(x) = sum_k (-1)^k x^(2k) / (2k+1)!, differentiated term by term, in Horner form in x^2.
    coefs = [(-1) ** k / math.factorial(2 * k + 1) * math.perm(2 * k, deriv) for k in range(_TERMS)]
    x2 = x * x
    if deriv == 1:  # odd: x * poly(x^2) over the terms k >= 1
        poly = [coefs[k] for k in range(1, _TERMS)]
    else:  # even: poly(x^2) over k >= deriv / 2
        poly = [coefs[k] for k in range(deriv // 2, _TERMS)]
    acc = ca.SX(poly[-1])
    for c in reversed(poly[:-1]):
        acc = acc * x2 + c
    return x * acc if deriv == 1 else acc


def casadi_sinc(x: ca.SX, deriv: int) -> ca.SX:
    """sinc (deriv = 0) or its first or second derivative at x, CasADi SX."""
    small = ca.fabs(x) < X_SERIES
    inv = 1 / ca.if_else(small, 1.0, x)  # keeps the closed form finite where it is not used
    s, c = ca.sin(x), ca.cos(x)  # the same nodes as the joint angle's phasor: computed once
    if deriv == 0:
        closed = s * inv
    elif deriv == 1:
        closed = (c - s * inv) * inv
    elif deriv == 2:
        closed = (-s - 2 * (c - s * inv) * inv) * inv
    else:
        raise ValueError(f"sinc derivative order {deriv} is not provided (0, 1 or 2)")
    return ca.if_else(small, _series(x, deriv), closed)


CASADI_FUNCTIONS = {
    "sinc0": lambda x: casadi_sinc(x, 0),
    "sinc1": lambda x: casadi_sinc(x, 1),
    "sinc2": lambda x: casadi_sinc(x, 2),
}
