"""The accuracy-controlled RK4 step (model/steps.py): the promised marker error, against 1/1200 s.

The step a swim is given for ``tol`` must keep its marker within ``tol`` of the converged
track everywhere along it, over MODEL.md Sec. 9's accepted range up to 6 Hz, turns
included; whether the step came from the gait table or was measured by step doubling.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import werofi_cg
from werofi_cg.model import steps
from werofi_cg.model.compiled import compiled
from werofi_cg.model.fingerprint import dynamics_fingerprint

TOL = steps.DEFAULT_TOL
REFERENCE_STEP = 1 / 1200


def _error(**kw: float) -> tuple[float, werofi_cg.Swim]:
    swim = werofi_cg.simulate(rate=50.0, **kw)
    ref = werofi_cg.simulate(rate=50.0, step=REFERENCE_STEP, **kw)
    return float(np.max(np.hypot(swim.x - ref.x, swim.y - ref.y))), swim


def _gaits(n: int, seed: int) -> list[dict[str, float]]:
    """Gaits across the accepted range up to 6 Hz: log-uniform f and a, any bias, 5-60 s."""
    rng = np.random.default_rng(seed)
    out = [
        {"frequency": 2.0, "amplitude": 0.085, "bias": 0.0, "duration": 10.0},  # the reference swim
        {"frequency": 6.0, "amplitude": 0.2, "bias": math.pi / 2, "duration": 60.0},  # the table's hardest corner
        {"frequency": 6.0, "amplitude": 0.2, "bias": -math.pi / 2, "duration": 45.0},
        {"frequency": 0.2, "amplitude": 0.09, "bias": 0.3, "duration": 20.0},  # below the table: measured
    ]
    for _ in range(n):
        out.append(
            {
                "frequency": float(np.exp(rng.uniform(np.log(0.5), np.log(6.0)))),
                "amplitude": float(np.exp(rng.uniform(np.log(0.005), np.log(0.2)))),
                "bias": float(rng.uniform(-math.pi / 2, math.pi / 2)),
                "duration": float(rng.uniform(5.0, 60.0)),
            }
        )
    return out


@pytest.mark.parametrize(
    "gait", _gaits(16, seed=12), ids=lambda g: "f{frequency:.2f}_a{amplitude:.3f}_b{bias:+.2f}".format(**g)
)
def test_the_tolerance_holds_over_the_accepted_range(gait: dict[str, float]) -> None:
    err, swim = _error(**gait)
    assert err <= TOL, f"{swim.step_source} step {swim.step:.4g} s: marker {err:.3g} m from the converged track"
    assert swim.step > REFERENCE_STEP  # a step that meets the tolerance by being the reference proves nothing


@pytest.mark.parametrize(
    "params",
    [
        {"c_m": 0.6, "K_s": 4.0, "c_d3": 0.5},  # other physics: the table does not apply
        {"cpg0": (math.pi / 2, 0.0), "frequency": 5.0},
        {"u_cx": 0.05, "u_cy": -0.03, "bias": 0.4, "frequency": 3.0},  # an effect switched on
    ],
)
def test_a_measured_step_holds_where_the_table_does_not_apply(params: dict[str, object]) -> None:
    kw = {"duration": 20.0} | params
    err, swim = _error(**kw)
    assert swim.step_source == "measured"
    assert err <= TOL


def test_the_table_serves_the_library_fish_and_was_measured_on_its_generated_c() -> None:
    table = json.loads(steps.TABLE_PATH.read_text())
    assert table["dynamics"] == dynamics_fingerprint(compiled()), "the dynamics changed: run python -m bench.step_table"
    assert table["worst_doubling_accepted_error_over_tol"] <= 1.0  # step doubling never accepted a step over tol
    assert table["check"]["worst_table_error_over_tol"] <= 1.0  # nor did either step on random gaits
    assert table["check"]["worst_measured_error_over_tol"] <= 1.0
    assert werofi_cg.simulate(duration=10.0).step_source == "table"
    assert werofi_cg.simulate(duration=10.0, c_m=0.31).step_source == "measured"
    assert werofi_cg.simulate(duration=10.0, step=0.004).step_source == "fixed"


def test_a_tighter_tolerance_gives_a_smaller_step_and_a_smaller_error() -> None:
    loose, swim_loose = _error(duration=20.0, frequency=3.0, tol=1e-3)
    tight, swim_tight = _error(duration=20.0, frequency=3.0, tol=1e-5)
    assert swim_tight.step < swim_loose.step
    assert tight <= 1e-5 and loose <= 1e-3 and tight < loose


def test_cubic_sampling_is_exact_for_cubics_and_on_nodes() -> None:
    step, n = 0.07, 40
    grid_t = step * np.arange(n + 1)
    poly = np.column_stack([1 + 2 * grid_t - grid_t**2 + 0.5 * grid_t**3, np.sin(grid_t)])
    tau = np.concatenate([np.random.default_rng(0).uniform(0, step * n, 200), grid_t[[0, 7, n]]])
    got = steps.interpolate(poly, tau, step)
    assert np.allclose(got[:, 0], 1 + 2 * tau - tau**2 + 0.5 * tau**3, rtol=0, atol=1e-12)
    assert np.array_equal(got[-3:], poly[[0, 7, n]])  # a sample on a node takes that node, bit for bit


def test_step_doubling_picks_the_largest_ladder_step_within_tol() -> None:
    """A track whose error is exactly C h^4: the estimate (4/3 of the h : h/2 difference) decides."""
    c, duration, tol = 5e3, 4.0, 1e-4

    def markers(step: float, n_steps: int) -> np.ndarray:
        t = step * np.arange(n_steps + 1)
        return np.column_stack([t + c * step**4 * t / duration, 0 * t])

    chosen = steps.measure_step(markers, duration, tol, base=0.02)
    estimate = lambda h: steps.DOUBLING_FACTOR * c * (h**4 - (h / 2) ** 4)  # noqa: E731
    assert estimate(chosen) <= tol
    coarser = [0.02 / j for j in steps.LADDER if 0.02 / j > chosen]
    assert coarser and all(estimate(h) > tol for h in coarser)


def test_an_unreachable_tolerance_is_an_error_not_a_tiny_step() -> None:
    def markers(step: float, n_steps: int) -> np.ndarray:
        return np.random.default_rng(n_steps).normal(size=(n_steps + 1, 2))  # no step converges

    with pytest.raises(werofi_cg.SimulationError, match="no RK4 step"):
        steps.measure_step(markers, 1.0, 1e-4)


@pytest.mark.parametrize(
    "args",
    [
        ["werofi_cg.simulate", "--tol", "-1"],
        ["werofi_cg.simulate", "--tol", "nan"],
        ["werofi_cg.simulate", "--step", "0.01", "--tol", "1e-3"],
        ["werofi_cg.identify", "--tol", "0", "--out", "never_written"],
        ["werofi_cg.diagnose", "--tol", "inf", "--out", "never_written"],
    ],
)
def test_bad_tolerance_options_are_one_line_and_exit_2(args: list[str], tmp_path) -> None:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", *args], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and ("--tol" in done.stderr or "--step" in done.stderr)
    assert not (tmp_path / "never_written").exists()


def test_the_table_key_follows_the_dynamics_not_the_c() -> None:
    """The fingerprint changes with the physics (another default c_m) and not with a copy of the same model."""
    model = compiled()

    class OtherPhysics:
        def __init__(self, c_m: float) -> None:
            self.param_names, self.state_names = model.param_names, model.state_names
            self.simulate_steps = model.simulate_steps
            self._c_m = c_m

        def params(self, **values: float) -> np.ndarray:
            return model.params(**({"c_m": self._c_m} | values))

    same = dynamics_fingerprint.__wrapped__(OtherPhysics(model.param_info["c_m"].default))
    assert same == dynamics_fingerprint(model)
    assert dynamics_fingerprint.__wrapped__(OtherPhysics(0.5)) != same
