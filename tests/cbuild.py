"""Compiling the generated C in tests: the flags, and one gcc call that fails with gcc's own message."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from werofi_cg.model.build import CFLAGS

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
EXAMPLES = ROOT / "examples"
CC = os.environ.get("CC", "gcc")
HAVE_CC = shutil.which(CC) is not None
#: The project's usual flags for CasADi's C (the runtime's, model/build.py), as an object file.
CASADI_FLAGS = [f for f in CFLAGS if f != "-shared"]
#: What the API and the examples must pass (CasADi's own C need not be warning-free).
STRICT = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]
SANITIZE = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


def casadi_object() -> Path:
    """generated/werofi.c compiled with CASADI_FLAGS, once per source (the FMU builder's cached object)."""
    from werofi_cg.fmu.package import casadi_object as cached
    from werofi_cg.model.compiled import compiled

    return cached(compiled(GENERATED))


def gcc(*args: object) -> None:
    """Run the C compiler; on failure the test fails with its diagnostics."""
    done = subprocess.run([CC, *map(str, args)], capture_output=True, text=True)
    if done.returncode != 0:
        raise AssertionError(f"{CC} {' '.join(map(str, args))} failed:\n{done.stderr[-4000:]}")


def run(exe: Path, *args: object, env: dict[str, str] | None = None, check: bool = True) -> str:
    """Run a built program; its standard output (a failure shows its standard error)."""
    done = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, env=env)
    if check and done.returncode != 0:
        raise AssertionError(f"{exe.name} exited {done.returncode}:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}")
    return done.stdout


def sanitizer_env() -> dict[str, str]:
    return os.environ | {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}


def doc_blocks(path: Path, lang: str) -> list[str]:
    """The fenced code blocks of ``lang`` in a Markdown file, in order."""
    blocks, current = [], None
    for line in path.read_text().splitlines():
        if current is None and line.strip() == f"```{lang}":
            current = []
        elif current is not None and line.strip() == "```":
            blocks.append("\n".join(current) + "\n")
            current = None
        elif current is not None:
            current.append(line)
    return blocks
