"""How the start state moves with the parameters: the sensitivities' start S0 = d x0 / d theta.

``simulation.initial_state`` starts a swim at rest (dq = 0, CPG at chi = 0) with the fin at
its spring's rest angle and, when the swim is placed by a tracked point, O_0 where the marker
lands on that point:

    Phi(0)       = beta_2(0) / 2 = (k2 A_2(0) - k1 A_1(0)) / 2        (docs/model.md, Actuation)
    (X, Y)(0)    = point - R(Theta(0)) (marker_x, marker_y)           (anchored at the marker)

A_i(0) are the reels' start angles: at chi = 0 the reels stand at their biases b_i whatever
a servo effect does (effects shape the reel's oscillation, never its bias,
codegen/effects/base.py). So the assumptions a fit may revisit move the start, and so do
the biases:

    d Phi(0) / d k1 = -A_1(0) / 2,   d Phi(0) / d k2 = A_2(0) / 2,
    d Phi(0) / d b1 = -k1 / 2,       d Phi(0) / d b2 = k2 / 2,
    d (X, Y)(0) / d (marker_x, marker_y) = -R(Theta(0))   (0 when the swim is placed by O_0).

Nothing else in x0 depends on a parameter: Theta(0) and the CPG's start are given and the
rates are 0. A start that is not from rest is refused rather than differentiated wrongly.

The compiled sensitivities (``CompiledModel.simulate_sens``, generated ``werofi_simulate_sens``)
take S0 as an input: ``start_sensitivity`` gives it for the same ``dp`` direction block.
"""

from __future__ import annotations

import math

import numpy as np

from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel

#: States that must be 0 in a start from rest (initial_state's): the rates and the CPG's amplitude.
AT_REST = ("dX", "dY", "dTheta", "dPhi", "chi1", "chi2", "dchi1", "dchi2")


def start_jacobian(model: CompiledModel, x0: np.ndarray, p: np.ndarray, anchored: bool) -> np.ndarray:
    """d x0 / d p of ``initial_state``'s start, shape (n_states, n_params).

    Parameters
    ----------
    model : the compiled model (state and parameter layout from its manifest).
    x0 : (n_states,) the start, as ``initial_state(model, p, ...)`` made it.
    p : (n_params,) the parameters it was made with.
    anchored : whether the swim was placed by its marker on a tracked point
        (``initial_state(..., marker=...)``, as the identification does) rather than by O_0.

    Raises
    ------
    ValueError
        ``x0`` is not a start from rest (a rate or the CPG's amplitude is not 0).
    """
    x0, p = np.asarray(x0, dtype=float), np.asarray(p, dtype=float)
    names = model.state_names
    moving = [n for n in AT_REST if x0[names.index(n)] != 0.0]
    if moving:
        raise ValueError(f"start_jacobian needs a start from rest (initial_state's); {', '.join(moving)} not 0")
    jac = np.zeros((len(names), len(p)))
    reel = over_states(model, "shape", x0[None, :], p)["A"][0]
    i_phi = names.index("Phi")
    k1, k2 = float(p[model.index("k1")]), float(p[model.index("k2")])
    jac[i_phi, model.index("k1")] = -reel[0] / 2
    jac[i_phi, model.index("k2")] = reel[1] / 2
    jac[i_phi, model.index("b1")] = -k1 / 2
    jac[i_phi, model.index("b2")] = k2 / 2
    if anchored:
        theta = float(x0[names.index("Theta")])
        c, s = math.cos(theta), math.sin(theta)
        i_x, i_y, i_mx, i_my = names.index("X"), names.index("Y"), model.index("marker_x"), model.index("marker_y")
        jac[i_x, i_mx], jac[i_x, i_my] = -c, s
        jac[i_y, i_mx], jac[i_y, i_my] = -s, -c
    return jac


def start_sensitivity(
    model: CompiledModel, x0: np.ndarray, p: np.ndarray, dp: np.ndarray, anchored: bool
) -> np.ndarray:
    """S0 = d x0[:sens_states] / d theta for the direction block ``dp``, shape (sens_states, K).

    ``dp`` is ``simulate_sens``'s: (len(model.sens_parameters), K), d p[sens_parameters] / d theta.
    """
    jac = start_jacobian(model, x0, p, anchored)
    return jac[: model.sens_states][:, list(model.sens_parameters)] @ np.asarray(dp, dtype=float)
