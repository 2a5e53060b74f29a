"""Drag of a trailing tether: the README's add-an-effect walkthrough.

Not part of the library: load it with --effects examples/effects (see README).
"""

from dataclasses import dataclass

from codegen.effects.base import Effect, LinkForce, Terms, effect_param


@dataclass(frozen=True)
class TetherDrag(Effect):
    """Force -c_t v on the head CM, v its velocity relative to the water (head frame).

    A robot swimming on a power or data cable drags it along; at the low Reynolds
    numbers of a thin cable the drag is close to linear in speed (Stokes), so unlike
    the paper's quadratic drag it matters most at low frequencies, and no choice of
    the quadratic coefficients reproduces its speed-frequency curve.
    """

    name = "tether_drag"
    parameters = (effect_param("c_t", "N s/m", 2.0, "tether linear drag coefficient", 0.1),)
    reveal = "runs over a wide range of speeds (low frequencies)"

    def terms(self, ctx):
        head = ctx.links[0]
        rel = head.w - ctx.water_head
        return Terms(loads=(LinkForce(0, (-ctx.p["c_t"] * rel[0], -ctx.p["c_t"] * rel[1]), "head"),))


EFFECT = TetherDrag()
