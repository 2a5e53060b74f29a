"""Build a self-contained FMI 2.0 FMU of a generated model: sources, a compiled binary and modelDescription.xml.

The FMU holds no Python. Its ``sources/`` are the generated CasADi C and C API of the
model's folder (``<name>.c``, ``<name>_api.c`` and their headers) and the FMU's own
``<name>_fmu.c`` (csource.py), so a tool may compile it for any platform; its
``binaries/<platform>/<name>.so`` is that C compiled here with gcc against FMI 2.0's
standard headers, read as published from the installed FMPy package (``fmpy/c-code``),
never retyped. The CasADi C compiles once into a cached object (cache_root()/fmu, keyed
by its hash and the flags); the FMU's own C is small.

The co-simulation's step ``step_s`` starts at the step the runtime picks for the fish at
its start parameters and gait (model/simulation.py ``swim_step``: the gait table, or step
doubling), for the default experiment's 10 s and the default tolerance of 0.1 mm.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from werofi_cg.errors import UsageError
from werofi_cg.fmu.csource import fmu_source
from werofi_cg.fmu.description import KINDS, model_description
from werofi_cg.fmu.variables import GAIT_SET, table
from werofi_cg.model import steps
from werofi_cg.model.build import CFLAGS as LIBRARY_FLAGS
from werofi_cg.model.build import cache_root
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import experiment_params, initial_state, swim_step
from werofi_cg.outputs import atomic_path, write_atomic

STOP_TIME = 10.0  # s: the default experiment, and the swim the start step is chosen for
OUTPUT_INTERVAL = 0.02  # s: the default experiment's step, the runtime's 50 Hz
CFLAGS = tuple(f for f in LIBRARY_FLAGS if f != "-shared")  # the runtime's flags, as an object
STRICT = ("-std=c99", "-Wall", "-Wextra")
TOOL = "werofi_cg"


@dataclass(frozen=True)
class Built:
    """What went into an FMU: its path, GUID, kinds and the start of its co-simulation step."""

    path: Path
    guid: str
    kinds: tuple[str, ...]
    step: float
    step_source: str


def fmi2_headers() -> Path:
    """FMPy's copy of the FMI 2.0 standard headers (fmi2Functions.h and the two it includes)."""
    spec = importlib.util.find_spec("fmpy")
    folder = Path(spec.origin).parent / "c-code" if spec and spec.origin else None
    if folder is None or not (folder / "fmi2Functions.h").is_file():
        raise UsageError("building an FMU needs the FMI 2.0 headers FMPy ships: pip install 'werofi_cg[fmu]' (or fmpy)")
    return folder


def platform_folder() -> str:
    """FMI 2.0's name for this platform's binaries folder."""
    system, machine = platform.system(), platform.machine().lower()
    bits = "64" if machine in ("x86_64", "amd64", "aarch64", "arm64") else "32"
    names = {"Linux": "linux", "Darwin": "darwin"}
    if system not in names:
        raise UsageError(f"building an FMU's binary needs Linux or macOS with gcc; this is {system}")
    return names[system] + bits


def _gcc(args: Sequence[object], what: str) -> None:
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise UsageError(f"no C compiler '{cc}' on PATH: install gcc or set CC")
    done = subprocess.run([cc, *map(str, args)], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {what} failed: {done.stderr.strip()[:800]}")


def casadi_object(model: CompiledModel) -> Path:
    """The model's CasADi C compiled once into a position-independent object (cached by hash)."""
    source = model.generated / model.manifest["sources"]["library"][0]
    digest = hashlib.sha256(" ".join(CFLAGS).encode() + source.read_bytes()).hexdigest()[:16]
    target = cache_root() / "fmu" / f"{source.stem}_{digest}.o"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(target) as tmp:
            _gcc([*CFLAGS, "-c", source, "-o", tmp], source)
    return target


def start_values(model: CompiledModel, values: Mapping[str, float]) -> dict[str, float]:
    """Every parameter's start: the defaults, then ``values`` (a fit's) but for what the gait sets."""
    start = model.defaults()
    start.update({k: float(v) for k, v in values.items() if k not in GAIT_SET})
    return start


def build_fmu(
    model: CompiledModel,
    out: Path,
    kinds: Sequence[str] = KINDS,
    values: Mapping[str, float] | None = None,
    gait: tuple[float, float, float] | None = None,
) -> Built:
    """Write the FMU of ``model`` to ``out`` (atomically), for the FMI kinds ``kinds`` ("me", "cs").

    ``values``: start values of parameters by name (a fit's); ``gait``: the start of
    (frequency_hz, amplitude_m, bias_rad), default (2 Hz, a_ref, 0).
    """
    kinds = tuple(k for k in KINDS if k in kinds)
    if not kinds:
        raise UsageError(f"--kind: expected one of me, cs, both, got {kinds!r}")
    headers, folder = fmi2_headers(), platform_folder()
    gait = gait or (2.0, model.a_ref, 0.0)
    start = start_values(model, values or {})
    p = experiment_params(model, *gait, **{k: v for k, v in start.items() if k not in GAIT_SET})
    step, source = swim_step(model, p, initial_state(model, p), STOP_TIME, steps.DEFAULT_TOL, OUTPUT_INTERVAL)
    variables = table(model, start, gait, step)
    for v in variables:
        if v.start is not None and not (
            (v.minimum is None or v.start >= v.minimum) and (v.maximum is None or v.start <= v.maximum)
        ):
            raise UsageError(f"{v.name} = {v.start:g} is outside the range the FMU accepts [{v.minimum}, {v.maximum}]")
    man = model.manifest
    name = man["sources"]["api"][0].removesuffix("_api.c")
    own = f"{name}_fmu.c"
    c_files = [man["sources"]["library"][0], man["sources"]["api"][0], own]
    description = (
        f"{man['model']}: the generated dynamics of werofi_cg ({len(model.state_names)} states, "
        f"{len(model.param_names)} parameters; C sha256 {str(man.get('c_sha256', ''))[:12]})"
    )
    xml, guid = model_description(model, variables, name, c_files, kinds, description, TOOL, STOP_TIME)
    c_text = fmu_source(model, variables, guid, kinds, p, gait, step)
    files: dict[str, bytes] = {"modelDescription.xml": xml.encode()}
    for file in (man["sources"]["library"][0], f"{name}.h", man["sources"]["api"][0], f"{name}_api.h"):
        files[f"sources/{file}"] = (model.generated / file).read_bytes()
    files[f"sources/{own}"] = c_text.encode()
    files[f"binaries/{folder}/{name}.so"] = _binary(model, name, own, c_text, headers)
    write_atomic(out, _zip(files))
    return Built(Path(out), guid, kinds, step, source)


def _binary(model: CompiledModel, name: str, own: str, c_text: str, headers: Path) -> bytes:
    """The FMU's shared library: its own C and the C API, linked with the cached CasADi object."""
    obj = casadi_object(model)
    api = model.generated / model.manifest["sources"]["api"][0]
    with tempfile.TemporaryDirectory(prefix="werofi_fmu_") as tmp:
        src, lib = Path(tmp) / own, Path(tmp) / f"{name}.so"
        src.write_text(c_text)
        flags = [*CFLAGS, *STRICT, "-shared", f"-I{headers}", f"-I{model.generated}"]
        _gcc([*flags, src, api, obj, "-o", lib, "-lm"], own)
        return lib.read_bytes()


def _zip(files: Mapping[str, bytes]) -> bytes:
    """A zip of ``files`` with fixed times and order: the same FMU is the same bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(files):
            info = zipfile.ZipInfo(path, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if path.endswith(".so") else 0o644) << 16
            zf.writestr(info, files[path])
    return buf.getvalue()


def is_our_fmu(path: Path) -> bool:
    """Whether ``path`` is an FMU this package wrote (what --force may replace)."""
    try:
        with zipfile.ZipFile(path) as zf:
            head = zf.read("modelDescription.xml")[:1000].decode("utf-8", "replace")
    except (OSError, zipfile.BadZipFile, KeyError):
        return False
    return f'generationTool="{TOOL}"' in head
