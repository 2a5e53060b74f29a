"""Quadratic damping of the head's yaw rate."""

from dataclasses import dataclass

import sympy as sp

from codegen.effects.base import Effect, GeneralizedForce, Terms, effect_param


@dataclass(frozen=True)
class HeadYawDamping(Effect):
    """Moment -c_r |dTheta/dt| dTheta/dt on the head (generalized force on Theta).

    The paper's drag acts at each CM only, so a head turning about its own CM
    feels no resistance; a real head's ends sweep water sideways as it yaws,
    a moment quadratic in the yaw rate.
    """

    name = "head_yaw_damping"
    reveal = "turns and heading-rate data (an IMU yaw rate), which a speed track barely shows"
    parameters = (effect_param("c_r", "N m s^2", 1.0, "head yaw quadratic damping", 0.05),)

    def terms(self, ctx):
        rate = ctx.rate["Theta"]
        return Terms(loads=(GeneralizedForce("Theta", -ctx.p["c_r"] * sp.Abs(rate) * rate),))


EFFECT = HeadYawDamping()
