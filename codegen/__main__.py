"""``python -m codegen [--out DIR] [--effects DIR ...]``: derive the model and write generated/.

Writes DIR/werofi.c, DIR/werofi.h (CasADi's C, with the state and parameter
layout in a comment), DIR/werofi_sim.c, DIR/werofi_sim.h (the simulation loop)
and DIR/manifest.json (layout, parameter table, chain, operation counts, a hash
of the C). Output is byte-for-byte reproducible for a
given SymPy and CasADi version (both pinned in pyproject.toml).

``--effects DIR`` (repeatable) adds the effect files of DIR after the library's
(see codegen/effects/__init__.py for the order). For older scripts the folders
of the environment variable WEROFI_EXTRA_EFFECTS (separated by os.pathsep) are
still honoured, before those of ``--effects``. A broken effect file is one line
on stderr and exit code 2, before any derivation and with nothing written.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import sympy as sp

from codegen.chain import WEROFI
from codegen.csim import sources
from codegen.derive import Model, derive
from codegen.effects import EffectError, library
from codegen.emit import functions
from codegen.parameters import A_REF, GAMMA_REF, STATE
from codegen.sensitivity import Sensitivity
from codegen.sensitivity import generate as sensitivity_code

NAME = "werofi"
#: Legacy way to name extra effect folders; ``--effects`` is the explicit one.
ENV_EFFECTS = "WEROFI_EXTRA_EFFECTS"


def _write(path: Path, text: str) -> None:
    # Write atomically so an interrupted run never leaves a half-written file.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w", newline="\n") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def generate(out: Path, extra_folders: Sequence[Path] = ()) -> dict[str, object]:
    """Derive (with the effects of ``extra_folders`` after the library's), emit and write ``out``; the manifest.

    Nothing is written until everything is derived and emitted, so a refused
    effect (``EffectError``) or any other failure leaves ``out`` as it was.
    """
    model = derive(WEROFI, library(extra_folders))
    funcs, counts = functions(model)
    c_code, h_code = casadi_c(funcs)
    layout = (
        "/* werofi_cg generated model (do not edit; run `make codegen`).\n"
        f" * state x[{len(STATE)}]: {', '.join(STATE)}\n"
        f" * parameters p[{len(model.params)}]: {', '.join(q.name for q in model.params)}\n"
        " */\n"
    )
    c_code, h_code = layout + c_code, layout + h_code
    by_name = {f.name(): f for f in funcs}
    sens = sensitivity_code(by_name["ode"], by_name["marker"], [q.group for q in model.params])
    sim_h, sim_c = sources(by_name["rk4"], sens, layout, [q.name for q in model.params])
    manifest = manifest_of(model, funcs, counts, sens)
    manifest["c_sha256"] = hashlib.sha256((c_code + sim_c).encode()).hexdigest()
    out.mkdir(parents=True, exist_ok=True)
    _write(out / f"{NAME}.c", c_code)
    _write(out / f"{NAME}.h", h_code)
    _write(out / f"{NAME}_sim.c", sim_c)
    _write(out / f"{NAME}_sim.h", sim_h)
    _write(out / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    return manifest


def casadi_c(funcs: Sequence[ca.Function]) -> tuple[str, str]:
    """CasADi's C source and header of ``funcs`` (CasADi writes to the working folder, so a scratch one)."""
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
        return (Path(tmp) / f"{NAME}.c").read_text(), (Path(tmp) / f"{NAME}.h").read_text()


def manifest_of(
    model: Model, funcs: Sequence[ca.Function], counts: dict[str, int], sens: Sensitivity
) -> dict[str, object]:
    """The manifest the runtime reads (layout, parameter table, effects, chain, sensitivities), without the C's hash."""
    return {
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
        "sensitivities": {
            "simulate": "werofi_simulate_sens(x0, S0, p, P, h, n_steps, traj, straj) in werofi_sim.c",
            "marker": "werofi_marker_sens(n, xs, Ss, p, P, pos, dpos, vel, dvel, speed, dspeed) in werofi_sim.c",
            "directions": sens.lanes,
            "states": list(STATE[: sens.n_mech]),
            "parameters": [model.params[i].name for i in sens.parameters],
        },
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
    }


def effect_folders(given: Sequence[Path], environ: dict[str, str] | None = None) -> tuple[Path, ...]:
    """The extra effect folders: those of $WEROFI_EXTRA_EFFECTS, then ``given``, each once."""
    env = os.environ if environ is None else environ
    folders = [Path(f) for f in env.get(ENV_EFFECTS, "").split(os.pathsep) if f] + list(given)
    seen: set[Path] = set()
    unique = []
    for folder in folders:
        if folder.resolve() not in seen:
            seen.add(folder.resolve())
            unique.append(folder)
    return tuple(unique)


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit code (2 for a refused effect file, with one line on stderr)."""
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("generated"), help="output folder (default generated/)")
    parser.add_argument(
        "--effects",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help=f"a folder of extra effect files, after the library's (repeatable; also read from ${ENV_EFFECTS})",
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        manifest = generate(args.out, effect_folders(args.effects))
    except EffectError as exc:
        print(f"codegen: error: {exc}", file=sys.stderr)
        return 2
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
