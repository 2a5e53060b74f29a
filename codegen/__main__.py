"""``python -m codegen [--out DIR]``: derive the model and write generated/.

Writes DIR/werofi.c, DIR/werofi.h (CasADi's C, with the state and parameter
layout in a comment), DIR/werofi_sim.c, DIR/werofi_sim.h (the simulation loop)
and DIR/manifest.json (layout, parameter table, chain, operation counts, a hash
of the C). Output is byte-for-byte reproducible for a
given SymPy and CasADi version (both pinned in pyproject.toml).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import sympy as sp

from codegen.chain import WEROFI
from codegen.csim import sources
from codegen.derive import derive
from codegen.emit import functions
from codegen.parameters import A_REF, GAMMA_REF, STATE

NAME = "werofi"


def _write(path: Path, text: str) -> None:
    # Write atomically so an interrupted run never leaves a half-written file.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w", newline="\n") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def generate(out: Path) -> dict[str, object]:
    """Derive, emit and write generated/; returns the manifest."""
    model = derive(WEROFI)
    funcs, counts = functions(model)
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{NAME}.c", {"with_header": True, "prefix": ""})
        for f in funcs:
            cg.add(f)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg.generate()
        finally:
            os.chdir(cwd)
        c_code = (Path(tmp) / f"{NAME}.c").read_text()
        h_code = (Path(tmp) / f"{NAME}.h").read_text()
    layout = (
        "/* werofi_cg generated model (do not edit; run `make codegen`).\n"
        f" * state x[{len(STATE)}]: {', '.join(STATE)}\n"
        f" * parameters p[{len(model.params)}]: {', '.join(q.name for q in model.params)}\n"
        " */\n"
    )
    c_code, h_code = layout + c_code, layout + h_code
    sim_h, sim_c = sources(next(f for f in funcs if f.name() == "rk4"), layout)
    manifest = {
        "model": model.chain.name,
        "generator": {"sympy": sp.__version__, "casadi": ca.__version__},
        "state": list(STATE),
        "parameters": [q.as_dict() for q in model.params],
        "effects": [
            {
                "name": e.name,
                "parameters": [q.name for q in e.parameters],
                "reveal": e.reveal,
                "doc": " ".join((type(e).__doc__ or "").split()),
            }
            for e in model.effects
        ],
        "functions": [{"name": f.name(), "inputs": f.name_in(), "outputs": f.name_out()} for f in funcs],
        "simulate": "werofi_simulate(x0, p, h, n_steps, traj) in werofi_sim.c",
        "chain": {
            "body_length": model.chain.body_length,
            "rho": model.chain.rho,
            "links": [
                {
                    "name": lk.name,
                    "mass": lk.mass,
                    "length": lk.length,
                    "width": lk.width,
                    "cm": lk.cm,
                    "area_x": lk.area_x,
                    "area_y": lk.area_y,
                    "yaw_inertia": lk.yaw_inertia,
                }
                for lk in model.chain.links
            ],
        },
        "amplitude": {"a_ref": A_REF, "gamma_ref": list(GAMMA_REF)},
        "operation_counts": counts,
        "c_sha256": hashlib.sha256((c_code + sim_c).encode()).hexdigest(),
    }
    out.mkdir(parents=True, exist_ok=True)
    _write(out / f"{NAME}.c", c_code)
    _write(out / f"{NAME}.h", h_code)
    _write(out / f"{NAME}_sim.c", sim_c)
    _write(out / f"{NAME}_sim.h", sim_h)
    _write(out / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("generated"), help="output folder (default generated/)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    manifest = generate(args.out)
    counts = manifest["operation_counts"]
    seconds = time.perf_counter() - start
    print(
        f"codegen: wrote {args.out}/ ({NAME}.c, {NAME}.h, {NAME}_sim.c, {NAME}_sim.h, manifest.json) "
        f"in {seconds:.1f} s; M,F after SymPy CSE: {counts['sympy_ops_M_F']} ops; ode: {counts['ode_instructions']} "
        "CasADi instructions"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
