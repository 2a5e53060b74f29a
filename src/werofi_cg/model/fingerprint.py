"""A fingerprint of a compiled model's dynamics: what the step table is keyed by.

Why not the hash of the C: the table (steps.py) holds the RK4 step each gait of the library fish
needs, and it stays right for any C that integrates the fish the same way. A new symbol prefix, a
new function beside ``rk4`` or an effect that is off at its default (0) changes the C but not one
trajectory at the default parameters; a change of the physics changes the trajectories. So the
key is the trajectory itself: a short reference swim at the model's defaults (a turn, so that
every state moves), its states rounded to 11 significant digits (well above round-off, far below
any physical change) and hashed.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np

from werofi_cg.model.compiled import CompiledModel

#: The reference swim: 1 s at 1/300 s, 2 Hz, the CPG bias 0.3 rad, from rest with the fin at 0.
REFERENCE = {"nu1": 2.0, "nu2": 2.0, "b1": 0.3, "b2": 0.3}
STEP, N_STEPS, DIGITS = 1 / 300, 300, 11


@functools.cache
def dynamics_fingerprint(model: CompiledModel) -> str:
    """The sha256 (16 hex digits) of the reference swim's states at ``model``'s default parameters."""
    names = set(model.param_names)
    p = model.params(**{k: v for k, v in REFERENCE.items() if k in names})
    x0 = np.zeros(len(model.state_names))
    states, failed = model.simulate_steps(x0, p, STEP, N_STEPS)
    if failed:
        return "diverged"
    text = ",".join(f"{v:.{DIGITS - 1}e}" for v in states.ravel())
    return hashlib.sha256(text.encode()).hexdigest()[:16]
