"""Viscous damping in the passive fin joint (PF-Joint)."""

from dataclasses import dataclass

from codegen.effects.base import Effect, GeneralizedForce, Terms, effect_param


@dataclass(frozen=True)
class PfDamping(Effect):
    """Moment -c_s d/dt(Phi - beta_2/2) on coordinate Phi (on every passive joint, its own deflection).

    The silicone skin and the peduncle dissipate energy when the fin bends
    relative to the end of the elastic tail; the paper's joint is a lossless
    spring. Damping acts on the spring's deflection rate, so a rigidly
    co-rotating fin feels none. A fish without a passive joint gets no term.
    """

    name = "pf_damping"
    reveal = "a tracked fin angle, or high-frequency runs near the fin joint's resonance (~10 Hz)"
    parameters = (effect_param("c_s", "N m s/rad", 0.1, "PF-joint viscous damping", 0.01),)

    def terms(self, ctx):
        loads = []
        for joint, rest_rate in ctx.rest_rate.items():  # the passive joints and their rest angles' rates
            deflection_rate = ctx.rate[joint] - rest_rate
            loads.append(GeneralizedForce(joint, -ctx.p["c_s"] * deflection_rate))
        return Terms(loads=tuple(loads))


EFFECT = PfDamping()
