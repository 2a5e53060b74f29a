"""A uniform, steady water current in the pool."""

import math
from dataclasses import dataclass

from codegen.effects.base import Effect, Terms, effect_param


@dataclass(frozen=True)
class WaterCurrent(Effect):
    """Drag sees the velocity relative to a uniform current u_c = (u_cx, u_cy).

    v = R(theta_i)^T (dr_i/dt - u_c) in every drag law (and in any load built
    on ``v_rel``). Added mass is unchanged: a steady uniform current exerts no
    pressure-gradient force. A current is seen in the data as a drift that
    depends on heading, so straight runs at several headings reveal it.
    """

    name = "water_current"
    reveal = "straight runs at several headings (a current drifts the fish with the water)"
    parameters = (
        effect_param("u_cx", "m/s", 0.3, "current along X_w", 0.02, lower=-0.3, minimum=-math.inf),
        effect_param("u_cy", "m/s", 0.3, "current along Y_w", 0.02, lower=-0.3, minimum=-math.inf),
    )

    def terms(self, ctx):
        return Terms(current=(ctx.p["u_cx"], ctx.p["u_cy"]))


EFFECT = WaterCurrent()
