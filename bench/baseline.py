"""The baseline: the same equations of motion lambdified from SymPy with NumPy.

This is the route a ``sympy.physics.mechanics`` user takes: derive M and F
symbolically, ``sympy.lambdify`` them, and solve M z = F with
``numpy.linalg.solve`` inside the right-hand side handed to
``scipy.integrate.solve_ivp``. To keep the comparison fair to the baseline it is
given the same head start the generated C has: the intermediate definitions are
evaluated once each, in order, and lambdify runs SymPy's common-subexpression
elimination, so the Python it executes has roughly the operation count of the C.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import sympy as sp

from codegen.derive import Model

#: Same switch-over point as codegen/special.py: the closed forms cancel badly near 0.
X_SERIES = 0.5
_TERMS = 8


def _series(x: np.ndarray, deriv: int) -> np.ndarray:
    # sinc(x) = sum_k (-1)^k x^(2k) / (2k+1)!, differentiated term by term (as codegen/special.py).
    total = np.zeros_like(x)
    for k in range(_TERMS):
        power = 2 * k - deriv
        if power < 0:
            continue
        total = total + (-1) ** k / math.factorial(2 * k + 1) * math.perm(2 * k, deriv) * x**power
    return total


def np_sinc0(x: float | np.ndarray) -> np.ndarray:
    """sin(x)/x; np.sinc is the normalized sinc and already finite at 0."""
    return np.sinc(np.asarray(x, dtype=float) / np.pi)


def np_sinc1(x: float | np.ndarray) -> np.ndarray:
    """d/dx sin(x)/x = (x cos x - sin x)/x^2, with the series below X_SERIES."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < X_SERIES
    xs = np.where(small, 1.0, x)  # keeps the unused closed form finite
    return np.where(small, _series(x, 1), (xs * np.cos(xs) - np.sin(xs)) / xs**2)


def np_sinc2(x: float | np.ndarray) -> np.ndarray:
    """d2/dx2 sin(x)/x = -sin x/x - 2 cos x/x^2 + 2 sin x/x^3, with the series below X_SERIES."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < X_SERIES
    xs = np.where(small, 1.0, x)
    s, c = np.sin(xs), np.cos(xs)
    return np.where(small, _series(x, 2), -s / xs - 2 * c / xs**2 + 2 * s / xs**3)


NUMPY_SINC = {"sinc0": np_sinc0, "sinc1": np_sinc1, "sinc2": np_sinc2}


def _cse_with_definitions(model: Model) -> Callable[[object], tuple[list, object]]:
    """A ``cse`` callable for lambdify that first assigns the model's definitions, in order.

    lambdify emits the returned replacements as sequential assignments, so each
    intermediate symbol (head-frame speeds, reel angles, chord lengths) is computed
    once and M, F and the CPG right-hand side refer to it by name.
    """
    names: Iterator[sp.Symbol] = sp.numbered_symbols("_b")

    def cse(exprs: object) -> tuple[list, object]:
        reps: list[tuple[sp.Symbol, sp.Expr]] = []
        for sym, expr in model.definitions:
            # CSE inside each definition only: a shared subexpression could otherwise be hoisted
            # above the definition of a symbol it uses.
            sub, (reduced,) = sp.cse([expr], symbols=names, order="canonical")
            reps += [*sub, (sym, reduced)]
        sub, reduced = sp.cse(exprs, symbols=names, order="canonical")
        return reps + list(sub), reduced

    return cse


def lambdified_rhs(model: Model) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
    """rhs(t, x, p) -> dx/dt from the lambdified M_h, F_h and CPG right-hand side.

    ddq = (R(Theta) A, ddTheta, ddPhi) with z = (A, ddTheta, ddPhi) = solve(M_h, F_h),
    exactly what codegen/emit.py builds in CasADi.
    """
    exprs = [model.mass, model.force, sp.Matrix(model.cpg_rhs)]
    f = sp.lambdify([model.x, model.p], exprs, modules=[NUMPY_SINC, "numpy"], cse=_cse_with_definitions(model))

    def rhs(t: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        mass, force, cpg = f(x, p)
        z = np.linalg.solve(mass, force.ravel())
        c, s = math.cos(x[2]), math.sin(x[2])
        ddq = (c * z[0] - s * z[1], s * z[0] + c * z[1], z[2], z[3])
        return np.concatenate([x[4:8], ddq, np.ravel(cpg)])

    return rhs
