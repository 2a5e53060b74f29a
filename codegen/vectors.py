"""The vectors of a chain's generated functions: its parameters ``p`` and its state ``x``, in order.

``layout`` is the parameter vector (parameters.py says what goes where and why it is an
ABI), ``state_names`` the state. Both are written into the manifest beside the code.
"""

from __future__ import annotations

from codegen.chain import Chain
from codegen.parameters import CPG, CPG_STATE, SINE_STATE, Param


def layout(
    effect_params: tuple[Param, ...],
    appended_params: tuple[Param, ...] = (),
    user_params: tuple[Param, ...] = (),
    *,
    chain: Chain,
) -> tuple[Param, ...]:
    """The full parameter vector of ``chain`` in order (``effects.parameter_layout`` gives the library fish).

    The fish's identified parameters, ``effect_params`` (the library's first effects), the
    CPG, the fish's drive gains and marker, its spine, ``appended_params`` (the library
    effects added since) and ``user_params`` (a user's effects), last. The vector is an
    ABI: nothing added later moves an index that existed before.
    """
    params = chain.hydro + effect_params + CPG + chain.drive + chain.marker + chain.spine
    params += appended_params + user_params
    names = [p.name for p in params]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameter names defined twice: {', '.join(dup)}")
    return params


def state_names(chain: Chain) -> tuple[str, ...]:
    """The state vector of ``chain``'s generated functions: q, dq (``d`` + each name), the CPG, the sine clock."""
    q = chain.coordinates
    return (*q, *(f"d{n}" for n in q), *CPG_STATE, *(SINE_STATE if chain.has_sine else ()))
