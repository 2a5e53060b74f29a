"""A generated function over many states: its ``<name>_map<n>`` chunk function, called chunk by chunk.

The generated C holds, for the functions evaluated along a whole swim (``marker``,
``servo``), a map over a fixed chunk of states in one C loop. It is called here
directly through ctypes, with CasADi's C calling convention (``f(arg, res, iw, w,
mem)``, dense column-major arrays), on numpy's own memory: converting a 14 x 256 array
to a casadi.DM costs about ten times what the C loop does, so a call through CasADi's
Python interface would cost more than the swim. The bindings and their work arrays are
built once per model and cached with it; they are not shared between threads.
"""

from __future__ import annotations

import ctypes
import threading
import weakref

import numpy as np

from werofi_cg.model.compiled import CompiledModel

_REAL_P = ctypes.POINTER(ctypes.c_double)
_INT = ctypes.c_longlong  # casadi_int in the generated code (werofi.h)


class ChunkFunction:
    """One generated ``<name>_map<n>``: inputs x (14 x n) and p, dense outputs, called through ctypes."""

    def __init__(self, model: CompiledModel, symbol: str) -> None:
        lib = ctypes.CDLL(str(model.library))
        info = model.function(symbol)  # names and shapes, from the same library
        self.chunk = int(info.size2_in(0))
        self.names = tuple(info.name_out())
        self.shapes = tuple((int(info.size1_out(k)), int(info.size2_out(k))) for k in range(info.n_out()))
        self.n_p = int(info.numel_in(1))
        sz = [_INT() for _ in range(4)]
        getattr(lib, f"{symbol}_work")(*(ctypes.byref(s) for s in sz))
        self._arg = (_REAL_P * max(int(sz[0].value), 2))()
        self._res = (_REAL_P * max(int(sz[1].value), len(self.names)))()
        self._iw = (_INT * max(int(sz[2].value), 1))()
        self._w = (ctypes.c_double * max(int(sz[3].value), 1))()
        self._call = getattr(lib, symbol)
        self._call.restype = ctypes.c_int
        self._lib = lib  # keeps the library loaded as long as the binding lives

    def __call__(self, x: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
        """Outputs at x (14 x chunk, Fortran order) and p, each of its generated shape."""
        outs = [np.zeros(shape, order="F") for shape in self.shapes]
        self._arg[0] = x.ctypes.data_as(_REAL_P)
        self._arg[1] = p.ctypes.data_as(_REAL_P)
        for k, out in enumerate(outs):
            self._res[k] = out.ctypes.data_as(_REAL_P)
        if self._call(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError("a generated chunk function failed")
        return outs


_CHUNK_FUNCS: weakref.WeakKeyDictionary[CompiledModel, dict[tuple[str, int], ChunkFunction]] = (
    weakref.WeakKeyDictionary()
)


def chunk_function(model: CompiledModel, name: str) -> ChunkFunction:
    """The generated ``<name>_map<n>`` of ``model``, bound once per model and thread."""
    funcs = _CHUNK_FUNCS.setdefault(model, {})
    key = (name, threading.get_ident())
    if key not in funcs:
        prefix = f"{name}_map"
        found = [f["name"] for f in model.manifest["functions"] if f["name"].startswith(prefix)]
        if not found:
            raise ValueError(f"{model.generated}: no {prefix}<n> function; regenerate it (make codegen)")
        funcs[key] = ChunkFunction(model, found[0])
    return funcs[key]


def over_states(model: CompiledModel, name: str, states: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
    """Outputs of generated function ``name`` at every state (n, 14), n rows each (a column is squeezed).

    The last chunk is padded by repeating the final state.
    """
    func = chunk_function(model, name)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    p = np.ascontiguousarray(p, dtype=float)
    if p.size != func.n_p:
        raise ValueError(f"p has {p.size} entries; the model's {name} takes {func.n_p}")
    n, chunk = states.shape[0], func.chunk
    padded = np.vstack([states, np.repeat(states[-1:], (-n) % chunk, axis=0)])
    parts: list[list[np.ndarray]] = [[] for _ in func.names]
    for k in range(0, padded.shape[0], chunk):
        for part, value in zip(parts, func(np.asfortranarray(padded[k : k + chunk].T), p)):
            part.append(value.T)
    stacked = {key: np.vstack(part)[:n] for key, part in zip(func.names, parts)}
    return {key: v[:, 0] if v.shape[1] == 1 else v for key, v in stacked.items()}


__all__ = ["ChunkFunction", "chunk_function", "over_states"]
