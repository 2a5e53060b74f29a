"""werofi_cg: the compiled WE-Rofi dynamics model and its identification.

The runtime never imports SymPy: it loads the C that ``make codegen`` wrote
into generated/ (compiling it with gcc on first use).

>>> from werofi_cg import simulate
>>> swim = simulate(frequency=2.0, duration=4.0)
>>> swim.t.shape == swim.speed.shape
True
"""

from werofi_cg.errors import SimulationError, UsageError

_LAZY = {
    "simulate": "werofi_cg.model.simulation",
    "Swim": "werofi_cg.model.simulation",
    "steady_speed": "werofi_cg.model.measures",
    "compiled": "werofi_cg.model.compiled",
    "load_fish": "werofi_cg.model.fishes",
}

__all__ = ["SimulationError", "Swim", "UsageError", "compiled", "load_fish", "simulate", "steady_speed"]


def __getattr__(name: str) -> object:
    # Lazy, so that `python -m werofi_cg.build` runs before anything loads the library.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'werofi_cg' has no attribute {name!r}")
