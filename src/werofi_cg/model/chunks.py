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

_INT = ctypes.c_longlong  # casadi_int in the generated code (werofi.h)


class ChunkFunction:
    """One generated ``<name>_map<n>``: inputs x (14 x n) and p, dense outputs, called through ctypes."""

    def __init__(self, model: CompiledModel, name: str) -> None:
        lib = ctypes.CDLL(str(model.library))
        info = model.function(name)  # names and shapes, from the same library
        symbol = model.symbol(name)  # the C name, with the model's prefix (manifest)
        self.chunk = int(info.size2_in(0))
        self.names = tuple(info.name_out())
        self.shapes = tuple((int(info.size1_out(k)), int(info.size2_out(k))) for k in range(info.n_out()))
        self.n_p = int(info.numel_in(1))
        sz = [_INT() for _ in range(4)]
        getattr(lib, f"{symbol}_work")(*(ctypes.byref(s) for s in sz))
        # Pointer arrays as void*: assigning an address is then an integer store, not a ctypes cast.
        self._arg = (ctypes.c_void_p * max(int(sz[0].value), 2))()
        self._res = (ctypes.c_void_p * max(int(sz[1].value), len(self.names)))()
        self._iw = (_INT * max(int(sz[2].value), 1))()
        self._w = (ctypes.c_double * max(int(sz[3].value), 1))()
        self._call = getattr(lib, symbol)
        self._call.restype = ctypes.c_int
        self._lib = lib  # keeps the library loaded as long as the binding lives

    def run(self, states: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
        """Outputs at every row of ``states`` (n, 14), each (n, rows of the output), chunk by chunk.

        A C-contiguous (n, 14) block of rows is, transposed, exactly the column-major 14 x chunk
        input, and a column-major output over all n padded states takes each chunk's output at
        an offset: no copy per chunk.
        """
        n, chunk = states.shape[0], self.chunk
        padded = np.ascontiguousarray(np.vstack([states, np.repeat(states[-1:], (-n) % chunk, axis=0)]))
        blocks = padded.shape[0] // chunk
        outs = [np.zeros((rows, blocks * cols), order="F") for rows, cols in self.shapes]
        row_bytes = padded.strides[0]
        self._arg[1] = p.ctypes.data
        base_x, bases = padded.ctypes.data, [o.ctypes.data for o in outs]
        out_bytes = [rows * cols * 8 for rows, cols in self.shapes]  # one chunk's output, column-major
        for k in range(blocks):
            self._arg[0] = base_x + k * chunk * row_bytes
            for j, (b, size) in enumerate(zip(bases, out_bytes)):
                self._res[j] = b + k * size
            if self._call(self._arg, self._res, self._iw, self._w, 0):
                raise RuntimeError("a generated chunk function failed")
        return [o[:, :n].T for o in outs]


_CHUNK_FUNCS: weakref.WeakKeyDictionary[CompiledModel, dict[tuple[str, int], ChunkFunction]] = (
    weakref.WeakKeyDictionary()
)


def chunk_function(model: CompiledModel, name: str) -> ChunkFunction:
    """The generated ``<name>_map<n>`` of ``model``, bound once per model and thread."""
    funcs = _CHUNK_FUNCS.setdefault(model, {})
    key = (name, threading.get_ident())
    if key not in funcs:
        prefix = f"{name}_map"
        names = [f["name"] for f in model.manifest["functions"]]
        # A function with no map (``shape``) is bound as it is, a chunk of one: for one state or a few.
        found = [n for n in names if n.startswith(prefix)] or [n for n in names if n == name]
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
    outs = func.run(states, p)
    return {key: v[:, 0] if v.shape[1] == 1 else v for key, v in zip(func.names, outs)}


__all__ = ["ChunkFunction", "chunk_function", "over_states"]
