"""generated/ is what `make codegen` writes, byte for byte; the runtime stands without SymPy."""

import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen")
    env = os.environ | {"PYTHONHASHSEED": "random"}  # reproducible whatever the hash seed
    subprocess.run(
        [sys.executable, "-m", "codegen", "--out", str(out)], cwd=ROOT, env=env, check=True, capture_output=True
    )
    return out


def test_generated_matches_codegen(regenerated):
    committed = sorted(p.name for p in (ROOT / "generated").iterdir())
    assert committed == sorted(p.name for p in regenerated.iterdir())
    for name in committed:
        assert filecmp.cmp(ROOT / "generated" / name, regenerated / name, shallow=False), (
            f"generated/{name} differs from what `make codegen` writes: run `make codegen` and commit"
        )


def test_codegen_twice_is_identical(regenerated, tmp_path):
    subprocess.run([sys.executable, "-m", "codegen", "--out", str(tmp_path)], cwd=ROOT, check=True, capture_output=True)
    for p in regenerated.iterdir():
        assert (tmp_path / p.name).read_bytes() == p.read_bytes()


def test_runtime_never_imports_sympy():
    code = (
        "import sys, werofi_cg, werofi_cg.cli.simulate, werofi_cg.measurements.dataset\n"
        "werofi_cg.simulate(duration=1.0)\n"
        "assert 'sympy' not in sys.modules, 'sympy imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_manifest_layout_is_the_codegen_layout():
    from codegen.effects import library, parameter_layout
    from codegen.parameters import STATE

    man = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert man["state"] == list(STATE)
    params = parameter_layout(library())
    assert [r["name"] for r in man["parameters"]] == [q.name for q in params]
    table3 = {
        "c_m": 0.0100,
        "c_f0": 0.0123,
        "c_f12": 0.5949,
        "c_f3": 1.0,
        "c_d0": 2.1413,
        "c_d12": 10.0,
        "c_d3": 0.7232,
        "K_s": 1.5867,
    }
    rows = {r["name"]: r for r in man["parameters"]}
    for name, value in table3.items():
        assert rows[name]["default"] == value
    assert rows["c_d0"]["lower"] == 0.01 and rows["c_d0"]["upper"] == 10.0 and rows["c_d0"]["start"] == 1.28
    assert man["chain"]["body_length"] == pytest.approx(0.5585)


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_sinc_is_smooth_and_accurate_through_zero(deriv):
    # The chord length must be exact at beta = 0 and on both sides of the series/closed switch.
    from codegen.special import X_SERIES, casadi_sinc

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [casadi_sinc(x, deriv), ca.jacobian(casadi_sinc(x, deriv), x)])
    exact = [
        lambda v: np.sinc(v / np.pi),
        lambda v: (v * np.cos(v) - np.sin(v)) / v**2,
        lambda v: -np.sin(v) / v - 2 * np.cos(v) / v**2 + 2 * np.sin(v) / v**3,
    ]
    at_zero = [1.0, 0.0, -1 / 3]
    val, slope = (float(o) for o in f(0.0))
    assert val == pytest.approx(at_zero[deriv], abs=1e-15)
    assert np.isfinite(slope)
    for v in (X_SERIES * 0.999, X_SERIES * 1.001, 0.9, -1.3):
        assert float(f(v)[0]) == pytest.approx(exact[deriv](v), rel=1e-11, abs=1e-13)
