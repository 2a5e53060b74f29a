"""Angle-of-attack (lift-like) normal force on the caudal fin."""

from dataclasses import dataclass

from codegen.effects.base import Effect, LinkForce, Terms, effect_param


@dataclass(frozen=True)
class FinAoaForce(Effect):
    """In C_3, F_y += -1/2 c_n rho S_y,3 |v| v_y, |v| the full speed of CM_3.

    A flat plate at angle of attack alpha has a normal-force coefficient
    C_N = 2 pi sin(alpha), and v_y = |v| sin(alpha), so the force scales as
    |v| v_y rather than the cross-flow drag's |v_y| v_y. v is relative to the
    water when a current is on. c_n is 2 pi for an ideal thin plate.
    """

    name = "fin_aoa_force"
    reveal = "runs at other amplitudes and frequencies (5 Hz, 6.5 cm), where its speed signature departs from drag"
    parameters = (effect_param("c_n", "-", 10.0, "caudal-fin normal-force coefficient", 2.0),)

    def terms(self, ctx):
        fin = ctx.links[-1]
        vx, vy = fin.v_rel
        force_y = -0.5 * ctx.p["c_n"] * ctx.rho * fin.area_y * ctx.speed(vx, vy) * vy
        return Terms(loads=(LinkForce(len(ctx.links) - 1, (0, force_y), "link"),))


EFFECT = FinAoaForce()
