"""The diagnosis does not credit an effect with the escape from the baseline's local optimum.

With a misspecified or stuck baseline, a refit started from it may find a deeper valley
that the baseline reaches alone. Before an effect is named, the baseline is refitted from
that refit's baseline parameters (diagnose/refits.py); the gain must then be the effect's.
"""

from __future__ import annotations

from werofi_cg.diagnose.refits import diagnose
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.compiled import compiled

RUNS = [Spec("f1.50", 1.5), Spec("f2.50", 2.5, heading=1.0), Spec("turn", 2.0, b=0.4, heading=2.0)]


def test_a_stuck_baseline_is_refitted_before_an_effect_is_named(tmp_path):
    data = load_dataset(make_dataset(tmp_path / "set", RUNS, {}, noise=0.001, seed=4, duration=10.0))
    # No effect in the data; the baseline given is far from the optimum, as a stuck fit would be.
    stuck = compiled().defaults() | {"c_d0": 6.0, "c_d12": 2.0, "K_s": 0.6}
    record, base, _ = diagnose(data, {n: stuck[n] for n in ("c_d0", "c_d12", "K_s")}, top=1, verbose=False)
    assert record.baseline_note is not None and "local optimum" in record.baseline_note
    assert record.best is None  # nothing is missing: the gain was the baseline's own
    assert record.error_percent < 1.2 * record.noise_floor_percent
    assert base.status_ == "given"  # the re-diagnosis starts from the deeper baseline as found


def test_a_converged_baseline_is_left_alone(tmp_path):
    data = load_dataset(make_dataset(tmp_path / "set", RUNS, {"u_cx": 0.02}, noise=0.001, seed=4, duration=10.0))
    record, _, _ = diagnose(data, top=1, verbose=False)
    assert record.best == "water_current" and record.baseline_note is None
