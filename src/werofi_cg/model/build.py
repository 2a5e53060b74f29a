"""Find a generated model's C and compile it into a shared library with gcc, once.

A *generated folder* holds what ``python -m codegen`` wrote: ``werofi.c``,
``werofi_sim.c``, the C API ``werofi_api.c``, their headers and ``manifest.json``, whose
``sources`` name the files and ``prefix`` the start of every symbol (another fish's folder
names its own). The library's model is the repository's ``generated/`` in a checkout, or
the copy a wheel carries as package data (``werofi_cg/_generated``) in an installed package.

The runtime's library is the manifest's ``sources.library``, with one change: CasADi's
``external`` finds a function's derivatives by the names ``fwd<n>_<function>`` and
``adj1_<function>``, while the generated C names them ``<prefix>casadi_fwd<n>_<name>`` so
that every symbol starts with the prefix. The build gives them back CasADi's names
(``casadi_name`` in the manifest) with one ``-D`` per symbol.

Libraries go to a per-user cache (``cache_root()``), named by a hash of the C sources
and the compiler flags, so an edited generated/ is never served by a stale binary and
two models never collide. A library is compiled on first use, with one line on stderr
saying so, into a temporary file that is then renamed into place: two processes
compiling at once each produce a whole library and the last rename wins, so no process
ever loads a half-written file.

Locations can be moved (tests, sandboxes): ``WEROFI_CACHE`` for the cache root;
``WEROFI_GENERATED`` for the default model's folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

from werofi_cg.outputs import atomic_path

ROOT = Path(__file__).resolve().parents[3]
NAME = "werofi"
#: A manifest from before prefixes (an old cache or WEROFI_GENERATED folder) names no sources.
SOURCES = (f"{NAME}.c", f"{NAME}_sim.c")
CFLAGS = ("-O3", "-fPIC", "-shared")
#: What CasADi's code generator defines for each function ``f``: ``f`` and ``f<suffix>``.
CASADI_SUFFIXES = (
    "",
    "_checkout",
    "_release",
    "_incref",
    "_decref",
    "_n_in",
    "_n_out",
    "_default_in",
    "_name_in",
    "_name_out",
    "_sparsity_in",
    "_sparsity_out",
    "_work",
    "_work_bytes",
)


def generated_dir() -> Path:
    """The default model's generated folder: the checkout's generated/, else the installed copy."""
    if "WEROFI_GENERATED" in os.environ:
        return Path(os.environ["WEROFI_GENERATED"])
    checkout = ROOT / "generated"
    if (checkout / "manifest.json").is_file() and (ROOT / "codegen").is_dir():
        return checkout
    return Path(str(resources.files("werofi_cg") / "_generated"))


def cache_root() -> Path:
    """Per-user cache of compiled libraries and extended models."""
    if "WEROFI_CACHE" in os.environ:
        return Path(os.environ["WEROFI_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "werofi_cg"


def manifest(generated: Path | None = None) -> dict:
    """The layout and parameter table written by ``python -m codegen``."""
    path = (generated or generated_dir()) / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `make codegen`")
    return json.loads(path.read_text())


def sources(man: dict) -> tuple[str, ...]:
    """The C files of the runtime's library (the manifest's ``sources.library``)."""
    return tuple(man.get("sources", {}).get("library", SOURCES))


def casadi_names(man: dict) -> tuple[str, ...]:
    """``-D`` flags that name each generated derivative as CasADi's ``external`` looks it up."""
    return tuple(
        f"-D{row['symbol']}{suffix}={row['casadi_name']}{suffix}"
        for row in man["functions"]
        if "casadi_name" in row
        for suffix in CASADI_SUFFIXES
    )


def library_path(generated: Path | None = None) -> Path:
    gen = generated or generated_dir()
    man = manifest(gen)
    digest = hashlib.sha256(" ".join(CFLAGS + casadi_names(man)).encode())
    for name in sources(man):
        digest.update((gen / name).read_bytes())
    stem = man.get("prefix", f"{NAME}_").rstrip("_")
    return cache_root() / "lib" / f"lib{stem}_{digest.hexdigest()[:16]}.so"


def build(generated: Path | None = None, force: bool = False, quiet: bool = False) -> Path:
    """Compile ``generated`` (default: the library's model) unless a library for exactly this source exists."""
    gen = generated or generated_dir()
    target = library_path(gen)
    if target.exists() and not force:
        return target
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"no C compiler '{cc}' on PATH: install gcc or set CC")
    target.parent.mkdir(parents=True, exist_ok=True)
    if not quiet:
        sys.stderr.write(f"werofi_cg: compiling the model in {gen} (once; cached in {target.parent})\n")
    # Each builder compiles into its own temporary file, renamed onto target when gcc succeeded.
    man = manifest(gen)
    with atomic_path(target, mode=0o755) as tmp:
        files = (str(gen / name) for name in sources(man))
        cmd = [cc, *CFLAGS, *casadi_names(man), f"-I{gen}", *files, "-o", str(tmp), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"compiling {gen} failed: {done.stderr.strip()[:500]}")
    return target


def library(generated: Path | None = None) -> Path:
    """Path of the compiled model, building it first if needed."""
    return build(generated)
