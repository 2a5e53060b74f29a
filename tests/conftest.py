import numpy as np
import pytest

from werofi_cg.model.compiled import CompiledModel, compiled

HYDRO_ZERO = {n: 0.0 for n in ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3")}


@pytest.fixture(scope="session")
def model() -> CompiledModel:
    return compiled()


def call(model: CompiledModel, name: str, *args):
    """Evaluate a compiled function; outputs as flat numpy arrays."""
    out = model.function(name)(*args)
    out = out if isinstance(out, tuple) else (out,)
    return tuple(np.asarray(o, dtype=float).squeeze() for o in out)


def random_state(rng: np.random.Generator, beta_zero: bool = False) -> np.ndarray:
    """A random but physical state: moving fish, CPG mid-swing (or at a straight tail)."""
    x = np.concatenate(
        [
            rng.uniform(-1, 1, 2),
            rng.uniform(-np.pi, np.pi, 1),
            rng.uniform(-0.4, 0.4, 1),
            rng.uniform(-0.3, 0.3, 2),
            rng.uniform(-1, 1, 2),
            rng.uniform(0, 2 * np.pi, 2),
            rng.uniform(0, 0.7, 2),
            rng.uniform(-1, 1, 2),
        ]
    )
    if beta_zero:
        x[10:12] = 0.0  # chi = 0 and b = 0 give A = 0, beta = 0
    return x
