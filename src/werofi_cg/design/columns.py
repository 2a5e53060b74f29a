"""The linear view of runs at the fit: baseline Jacobian columns and each candidate's signature.

J0 is the speed residual's Jacobian with respect to the baseline parameters at the fit (as
ranking.linearize takes it). A candidate's columns are not its derivative at 0 but the secant
to its typical value, J_E[:, j] = (r(phi_j = typical_j) - r(phi = 0)) / typical_j, each by one
more simulation: the signature at the typical value is what the criterion is about, and the
derivative at 0 can overstate it (the fin spring's damping near the fin's resonance: on the
pf_damping verification data of tests/test_design_verify.py, noncentrality 1176 from the
derivative, 692 from the secant, at the same baseline). The evaluation goes through the
identification's own Problem (compiled sensitivities, or CasADi's where a user effect has
none), so measured and planned runs are seen alike.
"""

from __future__ import annotations

import numpy as np

from werofi_cg.design.criterion import Candidate
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.problem import Problem
from werofi_cg.identify.runs import Setup


def baseline_columns(base: Identification, setups: list[Setup], at: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Over ``setups``, at baseline values ``at``: J0 (n, len(base.names_)) and the residual."""
    return _at(base.build(base.model_, setups), base.names_, at)


def _at(prob: Problem, names: list[str], at: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The speed Jacobian's columns of ``names`` (unscaled) and the residual, at ``at``."""
    jac, r0 = prob.speed_jacobian(prob.theta(at))
    j0 = (np.asarray(jac) / prob.scale)[:, [list(prob.names).index(n) for n in names]]
    return j0, np.asarray(r0).ravel()


def columns(
    base: Identification, setups: list[Setup], c: Candidate, at: dict[str, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Over ``setups``, at baseline values ``at``: J0 (n, len(base.names_)) with the candidate off, the
    candidate's secant columns (n, k) and the residual with the candidate at its typical value."""
    probe = base.variant([p for p in c.parameters if p not in base.names_], verbose=False)
    prob = probe.build(base.model_, setups)
    j0, r0 = _at(prob, base.names_, at)
    cols = []
    for p, typical in zip(c.parameters, c.typical):
        if typical == 0.0:
            cols.append(np.zeros_like(r0))
            continue
        r_on = np.asarray(prob.residuals(prob.theta(at | {p: typical}))).ravel()
        cols.append((r_on - r0) / typical)
    if len(c.parameters) == 1:
        r_alt = r0 + cols[0] * c.typical[0]
    else:
        r_alt = np.asarray(prob.residuals(prob.theta(at | dict(zip(c.parameters, c.typical))))).ravel()
    return j0, np.column_stack(cols), r_alt
