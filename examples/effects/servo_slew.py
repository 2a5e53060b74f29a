"""A rate- (slew-) limited servo: the second worked example of an effect of your own.

Not part of the library: load it with --effects examples/effects (see README). It shows
the reel interface of an effect (``reel_gain``, ``reel_phase_lag``) with a gain and a lag
that depend on the commanded amplitude (``ctx.amplitude``), not only on the frequency.
"""

from dataclasses import dataclass

import sympy as sp

from codegen.effects.base import Effect, Terms, effect_param

#: The fitted constants of the smooth describing function below (see the class docstring).
GAIN_SHARPNESS = 12
LAG_SCALE = 0.48


def describing_function(rho: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(gain, phase lag) of an ideal rate limiter driven by a sine of peak rate ``rho`` times its limit.

    Smooth fits, exact in both limits: gain 1 and lag 0 while the reel keeps up (rho <= 1);
    gain 4/(pi rho), the fundamental of the triangle wave a fully limited reel turns, and
    lag -> acos(pi/(2 rho)) beyond (rho >= 1.86). In between, the gain is within 0.7% and
    the lag within 0.04 rad of the exact ones (tests/test_servo_slew.py simulates the limiter).
    """
    m = GAIN_SHARPNESS
    gain = (1 + (sp.pi * rho / 4) ** m) ** sp.Rational(-1, m)
    u = 2 * rho / sp.pi
    lag = sp.atan(LAG_SCALE * u**6 / (1 + LAG_SCALE * u**5))
    return gain, lag


@dataclass(frozen=True)
class ServoSlew(Effect):
    """Each reel turns at most at the servo's top speed r = (pi/3)/t_60 (t_60: seconds per 60 degrees).

    A command chi cos(w t) asks for a peak rate w chi. While that is below r the reel
    follows; beyond it the reel runs at full speed from one turning point to the next and
    falls short of the commanded amplitude. An effect adds no states, so the servo is taken
    in steady oscillation, as its describing function of rho = w chi / r = 6 nu chi t_60
    (``describing_function``): phi_Di = N(rho_i) chi_i cos(xi_i - lag(rho_i)) + b_i, the bias
    passing unchanged. Off at t_60 = 0 (an infinitely fast servo).

    What tells it from servo_bandwidth: a rate limit's loss depends on w chi, the product of
    frequency and amplitude (halve the amplitude and a limited reel keeps up again), a
    first-order lag's 1/sqrt(1 + (w tau_s)^2) on the frequency alone; and a rate limit has a
    threshold (nothing is lost below rho = 1), a lag loses a little at every frequency. The
    paper's speed points lie at nearly one amplitude (9 cm): on them both say only that the
    reels fall short as f rises, and they cannot be told apart. Runs at two amplitudes at
    one high frequency can.
    """

    name = "servo_slew"
    reveal = "runs at two amplitudes at one high frequency (the loss depends on f times amplitude)"
    parameters = (effect_param("t_60", "s/60deg", 0.5, "servo time per 60 degrees at top speed", 0.12),)

    def terms(self, ctx):
        shaped = [describing_function(6 * nu * chi * ctx.p["t_60"]) for nu, chi in zip(ctx.nu, ctx.amplitude)]
        return Terms(reel_gain=tuple(g for g, _ in shaped), reel_phase_lag=tuple(lag for _, lag in shaped))


EFFECT = ServoSlew()
