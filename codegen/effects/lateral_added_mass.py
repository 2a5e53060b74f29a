"""Added mass across each link, beyond the paper's isotropic one."""

from dataclasses import dataclass

from codegen.effects.base import Effect, LinkForce, Terms, effect_param


@dataclass(frozen=True)
class LateralAddedMass(Effect):
    """In C_i, F_y = -c_my m_i a_y, a_y the lateral component of d2r_i/dt2.

    A slender body accelerating sideways drags far more water with it than
    one accelerating along its axis (a flat plate's lateral added mass is about
    rho pi (h/2)^2 per unit length). Proportional to acceleration, it enters
    the mass matrix.
    """

    name = "lateral_added_mass"
    reveal = "start-up transients and high-frequency runs, where lateral accelerations are large"
    parameters = (effect_param("c_my", "-", 10.0, "lateral added-mass coefficient", 0.5),)

    def terms(self, ctx):
        loads = []
        for i, link in enumerate(ctx.links):
            a_y = link.to_link(link.a)[1]
            loads.append(LinkForce(i, (0, -ctx.p["c_my"] * link.mass * a_y), "link"))
        return Terms(loads=tuple(loads))


EFFECT = LateralAddedMass()
