"""``python -m codegen [--fish FILE] [--out DIR] [--effects DIR ...] [--name STEM --prefix PREFIX]``: derive, write DIR.

Writes DIR/werofi.c, DIR/werofi.h (CasADi's C, with the state and parameter
layout in a comment), DIR/werofi_sim.c, DIR/werofi_sim.h (the simulation loop),
DIR/werofi_api.c, DIR/werofi_api.h (the C API for controller loops, capi.py) and
DIR/manifest.json (layout, parameter table, chain, operation counts, the prefix and
file names, a hash of the C). Output is byte-for-byte reproducible for a
given SymPy and CasADi version (both pinned in pyproject.toml).

``--fish FILE`` is the fish, a description file (docs/fishes.md; default
``fishes/werofi.toml``, WE-Rofi): the same derivation writes any chain of arcs, servo joints
and passive joints. A malformed file is one line on stderr naming the file and the key, and
exit code 2, before any derivation. ``--name`` is the file stem and ``--prefix`` the start of
every global symbol of the C (default the fish's ``symbol``, ``werofi`` and ``werofi_``; its
macros carry the prefix in upper case): models generated with different prefixes link into
one program. generated/ is the library fish's, with the defaults; other fishes go to the
runtime's cache (werofi_cg.model.fishes) or a folder the user names.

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
import re
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import sympy as sp

from codegen import capi
from codegen.chain import ArcJoint, Chain, CpgDrive, HoldDrive, PassiveJoint, PrescribedJoint, SineDrive
from codegen.csim import sources
from codegen.derive import Model, derive
from codegen.effects import EffectError, library
from codegen.emit import functions
from codegen.fish import FishError, library_fish, load_fish
from codegen.frames import frame_block, frames_sources
from codegen.parameters import A_REF, GAMMA_REF
from codegen.sensitivity import Sensitivity
from codegen.sensitivity import generate as sensitivity_code
from codegen.vectors import state_names

#: The library fish's file stem and prefix (fishes/werofi.toml's symbol); another fish's come from its file.
NAME = "werofi"
PREFIX = "werofi_"
#: CasADi's functions are <prefix>casadi_<name> (its calling convention, apart from the API's names).
CASADI = "casadi_"
#: Legacy way to name extra effect folders; ``--effects`` is the explicit one.
ENV_EFFECTS = "WEROFI_EXTRA_EFFECTS"


def _write(path: Path, text: str) -> None:
    # Write atomically so an interrupted run never leaves a half-written file.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w", newline="\n") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def check_names(name: str, prefix: str) -> None:
    """Refuse a file stem or prefix that is not a C identifier (a prefix ends in ``_``)."""
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise ValueError(f"name {name!r}: expected a C identifier for the file stem, e.g. werofi")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*_", prefix):
        raise ValueError(f"prefix {prefix!r}: expected a C identifier ending in '_', e.g. werofi_")


def generate(
    out: Path,
    extra_folders: Sequence[Path] = (),
    name: str | None = None,
    prefix: str | None = None,
    chain: Chain | None = None,
) -> dict[str, object]:
    """Derive ``chain`` (default the library fish) with the effects of ``extra_folders``, emit, write ``out``.

    ``name`` is the stem of the files, ``prefix`` the start of every global symbol (default:
    the fish's ``symbol`` and that with ``_``). Nothing is written until everything is
    derived and emitted, so a refused effect (``EffectError``) or any other failure leaves
    ``out`` as it was. Returns the manifest.
    """
    chain = chain if chain is not None else library_fish()
    name = chain.stem if name is None else name
    prefix = f"{chain.stem}_" if prefix is None else prefix
    check_names(name, prefix)
    model = derive(chain, library(extra_folders))
    state = state_names(chain)
    funcs, counts = functions(model, prefix + CASADI)
    c_code, h_code = casadi_c(funcs, name, prefix)
    layout = (
        "/* werofi_cg generated model (do not edit; run `make codegen`).\n"
        f" * state x[{len(state)}]: {', '.join(state)}\n"
        f" * parameters p[{len(model.params)}]: {', '.join(q.name for q in model.params)}\n"
        " */\n"
    )
    c_code, h_code = layout + c_code, layout + h_code
    by_name = {f.name().removeprefix(prefix + CASADI): f for f in funcs}
    sens = sensitivity_code(by_name["ode"], by_name["marker"], [q.group for q in model.params], 2 * model.mass.shape[0])
    frames = frames_sources(by_name["frames"], sens.parameters, sens.lanes, sens.n_mech, prefix)
    sim_h, sim_c = sources(by_name["rk4"], sens, layout, [q.name for q in model.params], name, prefix, frames)
    manifest = manifest_of(model, funcs, counts, sens, name, prefix)
    manifest["frames"] = frame_block(model.chain, prefix)
    manifest["dependencies"] = dependencies(by_name)
    api_h, api_c = capi.sources(manifest, by_name, name)
    api_h, api_c = layout + api_h, layout + api_c
    manifest["c_sha256"] = hashlib.sha256((c_code + sim_c + api_c).encode()).hexdigest()
    files = {
        f"{name}.c": c_code,
        f"{name}.h": h_code,
        f"{name}_sim.c": sim_c,
        f"{name}_sim.h": sim_h,
        f"{name}_api.c": api_c,
        f"{name}_api.h": api_h,
        "manifest.json": json.dumps(manifest, indent=1) + "\n",
    }
    out.mkdir(parents=True, exist_ok=True)
    for file, text in files.items():
        _write(out / file, text)
    return manifest


def casadi_c(funcs: Sequence[ca.Function], name: str = NAME, prefix: str = PREFIX) -> tuple[str, str]:
    """CasADi's C source and header of ``funcs`` (CasADi writes to the working folder, so a scratch one).

    CasADi's own helpers (``casadi_sq``, ``casadi_copy``, ...) are named ``<prefix>casadi_<helper>``
    in the C (CasADi's ``prefix`` option; its static functions and constants too).
    """
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": True, "prefix": prefix + CASADI.rstrip("_")})
        for f in funcs:
            cg.add(f)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg.generate()
        finally:
            os.chdir(cwd)
        return (Path(tmp) / f"{name}.c").read_text(), (Path(tmp) / f"{name}.h").read_text()


def function_rows(funcs: Sequence[ca.Function], prefix: str) -> list[dict[str, object]]:
    """The manifest's rows of ``funcs``: short name, C symbol, inputs, outputs; for a derivative what it is of.

    A derivative's ``casadi_name`` is the name CasADi's ``external`` looks it up by
    (``fwd1_<symbol of the function>``); the runtime's build gives it that name (model/build.py).
    """
    rows = []
    base = prefix + CASADI
    for f in funcs:
        short = f.name().removeprefix(base)
        row: dict[str, object] = {"name": short, "symbol": f.name(), "inputs": f.name_in(), "outputs": f.name_out()}
        kind, _, of = short.partition("_")
        if re.fullmatch(r"(fwd|adj)\d+", kind) and of:
            row |= {"derivative_of": of, "casadi_name": f"{kind}_{base}{of}"}
        rows.append(row)
    return rows


#: Outputs whose structural dependence on the state the manifest records (an FMU's ModelStructure).
DEPENDENT = {"ode": ("xdot",), "marker": ("pos", "vel", "speed"), "servo": ("tau", "P")}


def dependencies(by_name: dict[str, ca.Function]) -> dict[str, dict[str, list[list[int]]]]:
    """For each output row of ``DEPENDENT``, the indices of the states it depends on (CasADi's exact sparsity)."""
    out: dict[str, dict[str, list[list[int]]]] = {}
    for fname, names in DEPENDENT.items():
        f = by_name[fname]
        out[fname] = {}
        for o in names:
            sp = f.jac_sparsity(f.index_out(o), f.index_in("x"))
            rows: list[list[int]] = [[] for _ in range(sp.size1())]
            for r, c in zip(*sp.get_triplet()):
                rows[r].append(int(c))
            out[fname][o] = [sorted(r) for r in rows]
    return out


def manifest_of(
    model: Model,
    funcs: Sequence[ca.Function],
    counts: dict[str, int],
    sens: Sensitivity,
    name: str = NAME,
    prefix: str = PREFIX,
) -> dict[str, object]:
    """The manifest the runtime reads (layout, parameter table, effects, chain, sensitivities), without the C's hash."""
    state = list(state_names(model.chain))
    return {
        "model": model.chain.name,
        "generator": {"sympy": sp.__version__, "casadi": ca.__version__},
        "prefix": prefix,
        "sources": {
            "library": [f"{name}.c", f"{name}_sim.c"],
            "api": [f"{name}_api.c"],
            "headers": [f"{name}.h", f"{name}_sim.h", f"{name}_api.h"],
        },
        "state": state,
        "state_units": capi.state_units(state),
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
        "functions": function_rows(funcs, prefix),
        "loops": {k: f"{prefix}{k}" for k in ("simulate", "simulate_sens", "marker_sens", "frames_sens")},
        "simulate": f"{prefix}simulate(x0, p, h, n_steps, traj) in {name}_sim.c",
        "sensitivities": sensitivity_block(model, sens, state, name, prefix),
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
        "fish": fish_block(model.chain),
    }


def sensitivity_block(model: Model, sens: Sensitivity, state: list[str], name: str, prefix: str) -> dict[str, object]:
    """The manifest's record of the sensitivity loops: their calls, directions, states and parameters."""
    return {
        "simulate": f"{prefix}simulate_sens(x0, S0, p, P, h, n_steps, traj, straj) in {name}_sim.c",
        "marker": f"{prefix}marker_sens(n, xs, Ss, p, P, pos, dpos, vel, dvel, speed, dspeed) in {name}_sim.c",
        "directions": sens.lanes,
        "states": state[: sens.n_mech],
        "parameters": [model.params[i].name for i in sens.parameters],
    }


def fish_block(chain: Chain) -> dict[str, object]:
    """What the runtime needs of a fish beyond the layout: its name, coordinates, joint inputs, the passive
    joints' rest angles (half an input, or 0), the servos (drive, what they move, limits) and what a
    tail-tip amplitude scales. The tail tip is ``shape``'s ``tip``: the end of the last link, head frame.
    """
    rest, prev = [], None
    for lk in chain.links:
        if isinstance(lk.joint, PassiveJoint):
            rest.append({"coordinate": lk.joint.coordinate, "rest": prev})
        prev = lk.joint.beta if isinstance(lk.joint, ArcJoint) else None
    moves = {w.servo: ("wire", list(w.spans)) for w in chain.wires}
    moves |= {
        lk.joint.servo: ("joint", [lk.joint.angle]) for lk in chain.links if isinstance(lk.joint, PrescribedJoint)
    }
    servos = []
    for s in chain.servos:
        d = s.drive
        if isinstance(d, SineDrive):
            drive: dict[str, object] = {"kind": "sine", "amplitude": d.amplitude, "phase": d.phase, "bias": d.bias}
        elif isinstance(d, HoldDrive):
            drive = {"kind": "hold", "angle": d.angle}
        else:
            drive = {"kind": "cpg", "oscillator": d.oscillator, "gain": d.gain}
        kind, inputs = moves[s.name]
        servos.append(
            {
                "name": s.name,
                "drive": drive,
                "moves": kind,
                "inputs": inputs,
                "torque_limit": s.torque_limit,
                "power_limit": s.power_limit,
                "speed_limit": s.speed_limit,
                "angle_limit": s.angle_limit,
            }
        )
    return {
        "name": chain.name,
        "coordinates": list(chain.coordinates),
        "inputs": list(chain.prescribed_inputs),
        "passive": rest,
        "servos": servos,
        "amplitude_scale": chain.amplitude,
        "cpg_driven": [s.name for s in chain.servos if isinstance(s.drive, CpgDrive)],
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
    parser.add_argument(
        "--fish",
        type=Path,
        metavar="FILE",
        help="a fish description file (docs/fishes.md; default fishes/werofi.toml, the library fish)",
    )
    parser.add_argument("--name", metavar="STEM", help=f"file stem of the C (default the fish's symbol, {NAME})")
    parser.add_argument(
        "--prefix", metavar="PREFIX", help=f"start of every global C symbol (default the fish's symbol and _, {PREFIX})"
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        chain = load_fish(args.fish) if args.fish is not None else library_fish()
    except FishError as exc:
        print(f"codegen: error: {exc}", file=sys.stderr)
        return 2
    name = args.name if args.name is not None else chain.stem
    prefix = args.prefix if args.prefix is not None else f"{chain.stem}_"
    try:
        check_names(name, prefix)
    except ValueError as exc:
        print(f"codegen: error: --name/--prefix: {exc}", file=sys.stderr)
        return 2
    try:
        manifest = generate(args.out, effect_folders(args.effects), name, prefix, chain)
    except (EffectError, FishError) as exc:
        print(f"codegen: error: {exc}", file=sys.stderr)
        return 2
    counts = manifest["operation_counts"]
    seconds = time.perf_counter() - start
    print(
        f"codegen: wrote {args.out}/ ({', '.join(manifest['sources']['library'] + manifest['sources']['api'])}, "
        "their headers, manifest.json) "
        f"in {seconds:.1f} s; M,F after SymPy CSE: {counts['sympy_ops_M_F']} ops; ode: {counts['ode_instructions']} "
        "CasADi instructions"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
