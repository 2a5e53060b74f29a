"""A servo that follows its command through a first-order lag: the reels' roll-off with frequency."""

from dataclasses import dataclass

import sympy as sp

from codegen.effects.base import Effect, Terms, effect_param


@dataclass(frozen=True)
class ServoBandwidth(Effect):
    """Each reel follows its command through a first-order lag of time constant tau_s.

    Taken in steady oscillation (the CPG's frequency nu_i, w_i = 2 pi nu_i), the lag
    dy/dt = (A_i - y)/tau_s scales the oscillating part of the command by
    g_i = 1/sqrt(1 + (w_i tau_s)^2) and delays it by atan(w_i tau_s); the bias passes
    unchanged: phi_Di = g_i chi_i cos(xi_i - atan(w_i tau_s)) + b_i. At high frequency
    the reels no longer reach the commanded amplitude, so the swimming number falls
    with f. Near tau_s = 0 the gain loss is second order, 1 - (w tau_s)^2/2, while the
    lag, a pure time shift like servo_delay's, is invisible to speed data: the amplitude
    loss that grows with f is what tells it apart from servo_delay and from a wrong wire
    gain (a wrong k scales every frequency alike). A rate (slew) limit also rolls the
    reels off, but by an amount that depends on the amplitude too
    (examples/effects/servo_slew.py); runs at one amplitude cannot tell the two apart.
    """

    name = "servo_bandwidth"
    reveal = "runs at several frequencies at one amplitude (the loss grows with f), or logged reel angles A1/A2"
    parameters = (effect_param("tau_s", "s", 0.2, "servo time constant (first-order lag of each reel)", 0.03),)

    def terms(self, ctx):
        # The complex gain 1/(1 + j x) = (1 - j x)/(1 + x^2), x = w tau_s: its magnitude and
        # phase, the g and atan(x) above, need no square root or arctangent in this form.
        x = [2 * sp.pi * nu * ctx.p["tau_s"] for nu in ctx.nu]
        return Terms(reel_gain=tuple((1 / (1 + xi**2), -xi / (1 + xi**2)) for xi in x))


EFFECT = ServoBandwidth()
