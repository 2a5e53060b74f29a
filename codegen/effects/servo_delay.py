"""A fixed lag between the CPG command and the reels."""

from dataclasses import dataclass

import sympy as sp

from codegen.effects.base import Effect, Terms, effect_param


@dataclass(frozen=True)
class ServoDelay(Effect):
    """The reels lag the command by d seconds: phi_Di = chi_i cos(xi_i - 2 pi nu_i d) + b_i.

    Servos track their set point with a delay; after the CPG settles this is
    almost a pure time shift of the whole motion, so speed data alone barely
    see it: logged reel angles A1/A2 or start-up transients do.
    """

    name = "servo_delay"
    reveal = "logged reel angles A1/A2 against the CPG command, or start-up transients"
    parameters = (effect_param("d", "s", 0.2, "servo delay", 0.03),)

    def terms(self, ctx):
        return Terms(reel_phase_lag=tuple(2 * sp.pi * nu * ctx.p["d"] for nu in ctx.nu))


EFFECT = ServoDelay()
