"""Compile generated/ into a shared library with gcc, and find it again.

``python -m werofi_cg.build`` (``make build``) compiles; the runtime calls
``library()`` which builds on first use when the library is missing. The
library's name carries a hash of the C source, so an edited generated/ is never
served by a stale binary. Locations: ``WEROFI_GENERATED`` (default: the repo's
generated/) and ``WEROFI_BUILD`` (default: the repo's build/).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
NAME = "werofi"
SOURCES = (f"{NAME}.c", f"{NAME}_sim.c")
CFLAGS = ("-O3", "-fPIC", "-shared")


def generated_dir() -> Path:
    return Path(os.environ.get("WEROFI_GENERATED", ROOT / "generated"))


def build_dir() -> Path:
    return Path(os.environ.get("WEROFI_BUILD", ROOT / "build"))


def manifest() -> dict:
    """The layout and parameter table written by ``make codegen``."""
    path = generated_dir() / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `make codegen`")
    return json.loads(path.read_text())


def library_path() -> Path:
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((generated_dir() / name).read_bytes())
    digest = digest.hexdigest()[:16]
    return build_dir() / f"lib{NAME}_{digest}.so"


def build(force: bool = False) -> Path:
    """Compile generated/ unless a library for exactly this source exists."""
    target = library_path()
    if target.exists() and not force:
        return target
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"no C compiler '{cc}' on PATH: install gcc or set CC")
    target.parent.mkdir(parents=True, exist_ok=True)
    # Compile to a temporary name and rename, so concurrent first uses never load a half-written file.
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so")
    os.close(fd)
    gen = generated_dir()
    cmd = [cc, *CFLAGS, f"-I{gen}", *(str(gen / name) for name in SOURCES), "-o", tmp, "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"compiling {gen} failed: {done.stderr.strip()[:500]}")
    os.replace(tmp, target)
    return target


def library() -> Path:
    """Path of the compiled model, building it first if needed."""
    return build()
