"""The effect library: every module here (but ``base``) defines one ``EFFECT``.

A user adds an effect by writing one more module with a subclass of
``base.Effect`` and a module-level ``EFFECT = MyEffect()``, then ``make codegen``.
Effects are ordered by module name; that order fixes their parameters' place in
the parameter vector (written to generated/manifest.json).
"""

from __future__ import annotations

import importlib
import pkgutil

from codegen.effects.base import Effect


def library() -> tuple[Effect, ...]:
    """All effects found in this package, ordered by module name."""
    found = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name == "base" or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        effect = getattr(module, "EFFECT", None)
        if not isinstance(effect, Effect):
            raise TypeError(f"codegen/effects/{info.name}.py must define EFFECT = <an Effect instance>")
        found.append(effect)
    names = [e.name for e in found]
    if len(set(names)) != len(names):
        raise ValueError(f"effect names must be unique, got {names}")
    return tuple(found)
