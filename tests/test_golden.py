"""With every effect off the model is, bit for bit, the one before servo_bandwidth.

tests/golden/*.npz were written by tests/golden/make_golden.py from the commit before the
effect (and the reel gain it brought into the effect interface) existed: a straight swim,
a turn, a fast swim at k = 1.6 and one with every older effect on. The library model of
today, with tau_s = 0 (its default), must give the same states, marker, torques and powers
to the last bit: the gain 1/sqrt(1 + (w tau_s)^2) is exactly 1.0 and the lag atan(w tau_s)
exactly 0.0 there, and the generated expressions were built so that multiplying by that
1.0 and subtracting that 0.0 change no rounding.
"""

from pathlib import Path

import numpy as np
import pytest

from werofi_cg.model.chunks import over_states
from werofi_cg.model.servo import evaluate

GOLDEN = sorted((Path(__file__).parent / "golden").glob("*.npz"))


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_swim_is_bit_identical_to_the_golden_one(model, path):
    ref = np.load(path)
    values = dict(zip(ref["names"].tolist(), ref["values"].tolist()))
    p = model.params(**values)
    assert p[model.index("tau_s")] == 0.0  # the new effect is off: nothing else may change
    n_steps = (ref["states"].shape[0] - 1) * int(ref["every"])
    states, failed = model.simulate_steps(ref["x0"], p, float(ref["step"]), n_steps, with_start=True)
    assert failed == 0
    kept = states[:: int(ref["every"])]
    np.testing.assert_array_equal(kept, ref["states"])
    marker = over_states(model, "marker", kept, p)
    np.testing.assert_array_equal(marker["pos"], ref["pos"])
    np.testing.assert_array_equal(marker["speed"], ref["speed"])
    servo = evaluate(model, kept, p)
    for key in ("Q_beta", "tau", "P", "A", "dA", "P_water"):
        np.testing.assert_array_equal(servo[key], ref[f"servo_{key}"], err_msg=key)
