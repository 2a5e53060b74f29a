"""werofi_cg: the compiled WE-Rofi dynamics model and its identification.

The runtime never imports SymPy: it loads the C that ``make codegen`` wrote
into generated/ (compiling it with gcc on first use).

>>> from werofi_cg import simulate
>>> swim = simulate(frequency=2.0, duration=4.0)
>>> swim.t.shape == swim.speed.shape
True
"""

from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.model import compiled
from werofi_cg.swim import Swim, simulate, steady_speed

__all__ = ["SimulationError", "Swim", "UsageError", "compiled", "simulate", "steady_speed"]
