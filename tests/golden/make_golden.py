"""Write tests/golden/*.npz: reference swims of the model as it was before servo_bandwidth.

Run once, from the commit that predates the effect (``python tests/golden/make_golden.py``);
``tests/test_golden.py`` then checks that the model with every effect at 0 (servo_bandwidth
included) still gives these very bits. Each file holds the parameters by name (so the
check survives a longer parameter vector), the start state, the RK4 step and every
``EVERY``-th state, marker sample and servo output of the swim.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import compiled
from werofi_cg.model.servo import evaluate
from werofi_cg.model.simulation import experiment_params, initial_state

HERE = Path(__file__).resolve().parent
STEP, DURATION, EVERY = 1 / 300, 4.0, 5

#: name -> (frequency Hz, amplitude m, bias rad, heading rad, other parameters by name)
SWIMS = {
    "straight": (2.0, 0.085, 0.0, 0.0, {}),
    "turn": (2.0, 0.085, 0.47, 0.3, {}),
    "fast_k16": (5.0, 0.09, 0.0, 0.0, {"k1": 1.6, "k2": 1.6}),
    "effects_on": (
        3.0,
        0.07,
        -0.2,
        1.0,
        {
            "c_s": 0.01,
            "u_cx": 0.03,
            "u_cy": -0.02,
            "c_r": 0.01,
            "c_my": 0.3,
            "d": 0.03,
            "c_n": 0.8,
            "k1": 1.1,
            "k2": 0.9,
            "marker_x": 0.05,
            "marker_y": 0.01,
            "EI_1": 0.08,
        },
    ),
}


def swim(name: str) -> dict[str, np.ndarray]:
    """One reference swim's arrays."""
    model = compiled()
    f, a, b, heading, extra = SWIMS[name]
    p = experiment_params(model, f, a, b, None, **extra)
    x0 = initial_state(model, p, heading=heading, marker=(0.1, -0.2))
    states, failed = model.simulate_steps(x0, p, STEP, int(round(DURATION / STEP)), with_start=True)
    assert failed == 0, name
    kept = states[::EVERY]
    marker = over_states(model, "marker", kept, p)
    servo = evaluate(model, kept, p)
    return {
        "names": np.array(model.param_names),
        "values": p,
        "x0": x0,
        "step": np.array(STEP),
        "every": np.array(EVERY),
        "states": kept,
        "pos": marker["pos"],
        "speed": marker["speed"],
        **{f"servo_{k}": servo[k] for k in ("Q_beta", "tau", "P", "A", "dA", "P_water")},
    }


def main() -> None:
    for name in SWIMS:
        np.savez_compressed(HERE / f"{name}.npz", **swim(name))
        print(f"wrote {HERE / name}.npz")


if __name__ == "__main__":
    main()
