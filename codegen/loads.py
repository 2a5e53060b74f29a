"""Gather what the paper and the effects add to the model, refusing malformed effects.

Each effect's ``terms(ctx)`` is called here on the real context, before any of
the expensive steps of ``derive``, so that a mistake in a user's effect file (an
unknown parameter, a wrong return type, a load on a link that does not exist, a
symbol the generated code could not evaluate) is one line naming the file
rather than a traceback from deep inside SymPy or CasADi.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from codegen.context import Context
from codegen.effects import EffectError, one_line, origin
from codegen.effects.base import Effect, GeneralizedForce, LinkForce, LinkMoment, Load, Terms
from codegen.hydro import paper_loads

#: Terms fields that shape the reel angle (effects/base.py): each may use parameters and amplitudes only.
REEL_FIELDS = ("reel_phase_lag", "reel_gain")


@dataclass(frozen=True)
class Gathered:
    """All loads, the summed world-frame water velocity and reel phase lags, and the reel gains' product.

    ``gains``: per oscillator the complex product of the effects' reel gains as (Re, Im).
    """

    loads: tuple[Load, ...]
    current: tuple[sp.Expr, sp.Expr]
    lags: tuple[sp.Expr, ...]
    gains: tuple[tuple[sp.Expr, sp.Expr], ...]


def gather(effects: Sequence[Effect], ctx: Context, coordinates: Sequence[str]) -> Gathered:
    """The paper's loads plus every effect's terms; ``coordinates`` those a generalized force may act on."""
    known = ctx.symbols()
    loads = list(paper_loads(ctx))
    current = [sp.Integer(0), sp.Integer(0)]
    lags = [sp.Integer(0)] * len(ctx.nu)
    gains = [(sp.Integer(1), sp.Integer(0))] * len(ctx.nu)
    for eff in effects:
        terms = effect_terms(eff, ctx, coordinates, known)
        loads.extend(terms.loads)
        if terms.current is not None:
            current = [c + d for c, d in zip(current, terms.current)]
        if terms.reel_phase_lag is not None:
            lags = [c + d for c, d in zip(lags, terms.reel_phase_lag)]
        if terms.reel_gain is not None:
            gains = [_product(g, _complex(h)) for g, h in zip(gains, terms.reel_gain)]
    return Gathered(tuple(loads), (current[0], current[1]), tuple(lags), tuple(gains))


def _complex(gain: sp.Expr | tuple[sp.Expr, sp.Expr]) -> tuple[sp.Expr, sp.Expr]:
    """A reel gain as (Re, Im): a real one, or the pair as given."""
    if isinstance(gain, tuple | list):
        return sp.sympify(gain[0]), sp.sympify(gain[1])
    return sp.sympify(gain), sp.Integer(0)


def _product(a: tuple[sp.Expr, sp.Expr], b: tuple[sp.Expr, sp.Expr]) -> tuple[sp.Expr, sp.Expr]:
    """(Re, Im) of the product of two complex gains."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def effect_terms(eff: Effect, ctx: Context, coordinates: Sequence[str], known: set[sp.Symbol]) -> Terms:
    """``eff.terms(ctx)``, checked; any problem is an EffectError naming the effect's file."""
    where = origin(eff)
    try:
        terms = eff.terms(ctx)
    except KeyError as exc:
        raise EffectError(f"{where}: terms(ctx) looked up an unknown name {one_line(exc)} (KeyError)") from None
    except Exception as exc:  # whatever the user's code raises, report it as that file's problem
        raise EffectError(f"{where}: terms(ctx) raised {type(exc).__name__}: {one_line(exc)}") from None
    if not isinstance(terms, Terms):
        raise EffectError(f"{where}: terms(ctx) must return a Terms, got {type(terms).__name__}")
    try:
        exprs = _expressions(terms, ctx, coordinates)
        unknown = set().union(*(sp.sympify(e).free_symbols for e in exprs)) - known
    except (TypeError, ValueError, sp.SympifyError) as exc:
        raise EffectError(f"{where}: terms(ctx) returned malformed Terms: {one_line(exc)}") from None
    if unknown:
        names = ", ".join(sorted(s.name for s in unknown))
        raise EffectError(f"{where}: terms(ctx) uses symbols that are not in the context: {names}")
    allowed = set(ctx.p.values()) | set(ctx.amplitude)
    for field in REEL_FIELDS:
        used = set().union(*(sp.sympify(e).free_symbols for e in _flat(getattr(terms, field) or ()))) - allowed
        if used:
            names = ", ".join(sorted(s.name for s in used))
            raise EffectError(
                f"{where}: {field} may depend on parameters and ctx.amplitude only (the reel's rates are taken "
                f"through the CPG), but uses {names}"
            )
    return terms


def _expressions(terms: Terms, ctx: Context, coordinates: Sequence[str]) -> list[object]:
    """Every expression in ``terms``, after checking its structure (raises ValueError/TypeError)."""
    if not isinstance(terms.loads, tuple | list):
        raise TypeError(f"loads must be a tuple of loads, got {type(terms.loads).__name__}")
    exprs: list[object] = []
    for load in terms.loads:
        if isinstance(load, LinkForce | LinkMoment):
            if not isinstance(load.link, int) or not 0 <= load.link < len(ctx.links):
                raise ValueError(f"load on link {load.link!r}, but the links are 0..{len(ctx.links) - 1}")
        if isinstance(load, LinkForce):
            if len(load.force) != 2 or load.frame not in ("link", "head"):
                raise ValueError(f"a LinkForce needs 2 components and frame 'link' or 'head', got {load!r}")
            exprs += list(load.force)
        elif isinstance(load, LinkMoment):
            exprs.append(load.moment)
        elif isinstance(load, GeneralizedForce):
            if load.coordinate not in coordinates:
                raise ValueError(f"generalized force on {load.coordinate!r}, not one of {', '.join(coordinates)}")
            exprs.append(load.value)
        else:
            raise TypeError(f"{load!r} is not a LinkForce, LinkMoment or GeneralizedForce")
    for field, size in (("current", 2), *((f, len(ctx.nu)) for f in REEL_FIELDS)):
        value = getattr(terms, field)
        if value is not None:
            if len(value) != size:
                raise ValueError(f"{field} needs {size} components, got {len(value)}")
            if field == "reel_gain" and any(isinstance(g, tuple | list) and len(g) != 2 for g in value):
                raise ValueError("a complex reel_gain is a pair (Re, Im)")
            exprs += _flat(value)
    return exprs


def _flat(values: Sequence[object]) -> list[object]:
    """The expressions of a Terms field, complex gains' pairs taken apart."""
    return [e for v in values for e in (v if isinstance(v, tuple | list) else (v,))]
