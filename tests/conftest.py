import numpy as np
import pytest

from werofi_cg.model.compiled import CompiledModel, compiled

HYDRO_ZERO = {n: 0.0 for n in ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3")}
# A truth inside every bound, away from them: the synthetic sets of the identification tests.
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}


@pytest.fixture(scope="session")
def model() -> CompiledModel:
    return compiled()


@pytest.fixture(scope="session")
def two_runs(tmp_path_factory):
    """Two 6 s runs (1.5 Hz, 2.5 Hz) at TRUTH with 1 mm noise: small enough for repeated fits."""
    from werofi_cg.measurements.dataset import load_dataset
    from werofi_cg.measurements.synth import Spec, make_dataset

    runs = [Spec("a", 1.5, heading=0.3), Spec("b", 2.5, heading=2.0)]
    path = make_dataset(tmp_path_factory.mktemp("two-runs") / "set", runs, TRUTH, noise=0.001, seed=5, duration=6.0)
    return load_dataset(path)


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
