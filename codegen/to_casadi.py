"""Translate SymPy expressions into CasADi SX, sharing common subexpressions.

SymPy's ``cse`` finds the shared pieces; each is translated once and bound in
the environment, so the SX graph (and the C that CasADi writes from it) holds
every subexpression once.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import casadi as ca
import sympy as sp

from codegen.special import CASADI_FUNCTIONS

_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.tanh: ca.tanh,
    sp.atan: ca.atan,
}


class Translator:
    """Turns SymPy expressions into SX given SX values for their free symbols."""

    def __init__(self, env: Mapping[sp.Symbol, ca.SX]):
        self.env: dict[sp.Basic, ca.SX] = dict(env)

    def bind(self, symbol: sp.Symbol, expr: sp.Expr) -> None:
        self.env[symbol] = self(expr)

    def __call__(self, expr: sp.Basic) -> ca.SX:
        hit = self.env.get(expr)
        if hit is not None:
            return hit
        out = self._convert(expr)
        self.env[expr] = out
        return out

    def _convert(self, e: sp.Basic) -> ca.SX:
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi))
        if isinstance(e, sp.Symbol):
            raise KeyError(f"no value bound for symbol {e}")
        if isinstance(e, sp.Add):
            args = [self(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if isinstance(e, sp.Mul):
            num = [a for a in e.args if not (a.is_Pow and a.exp.is_negative)]
            den = [a.base**-a.exp for a in e.args if a.is_Pow and a.exp.is_negative]
            out = ca.SX(1.0)
            for a in num:
                out = out * self(a) if not (a == -1) else -out
            if den:
                d = self(den[0])
                for a in den[1:]:
                    d = d * self(a)
                out = out / d
            return out
        if isinstance(e, sp.Pow):
            base, exp = e.args
            b = self(base)
            if exp == 2:
                return b * b
            if exp == -1:
                return 1 / b
            if exp == sp.Rational(1, 2):
                return ca.sqrt(b)
            if exp.is_Integer and exp > 0:
                out = b
                for _ in range(int(exp) - 1):
                    out = out * b
                return out
            return b ** self(exp)
        if e.func in _UNARY:
            return _UNARY[e.func](self(e.args[0]))
        name = e.func.__name__
        if name in CASADI_FUNCTIONS:
            return CASADI_FUNCTIONS[name](self(e.args[0]))
        raise TypeError(f"cannot translate {e.func} ({e})")


def translate_cse(tr: Translator, exprs: Iterable[sp.Expr]) -> tuple[list[ca.SX], int]:
    """Translate ``exprs`` after SymPy CSE; returns the SX list and SymPy's op count."""
    exprs = list(exprs)
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_cse"), order="canonical")
    for sym, sub in reps:
        tr.bind(sym, sub)
    ops = sp.count_ops([r[1] for r in reps]) + sp.count_ops(reduced)
    return [tr(r) for r in reduced], int(ops)
