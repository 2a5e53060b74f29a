"""Fish models from their description files (docs/fishes.md), derived once and cached.

``load_fish(FILE)`` is the compiled model of the fish ``FILE`` describes. WE-Rofi's own
file (``fishes/werofi.toml``, byte for byte, with no effect files) is the library model of
generated/. Any other fish is derived the way effect files are, in model/extended.py's
bounded child process (the runtime never imports SymPy: ``python -m codegen --fish FILE
--out ...``), into a private folder renamed into ``cache_root()/fishes/<key>/`` when complete,
where the key hashes the code generator's sources, the effect files and the bytes of the
description. An edited file or generator gives a new key, never a stale model; a
malformed file is refused by the child with one line naming the file and the key, which
becomes this process's ``UsageError``. ``fish_model(FILE, out=DIR)`` derives into a folder
the user names instead (nothing is ever written beside generated/).

The shipped fishes are found by name too: ``werofi`` and ``robotshark`` (``BUNDLED``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from werofi_cg.errors import UsageError
from werofi_cg.model.build import ROOT, build, cache_root, generated_dir
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.extended import derive_fish, model_key

#: The shipped fishes by name: the library fish and the paper's comparison fish.
BUNDLED = {"werofi": "werofi.toml", "robotshark": "robotshark.toml"}
MARKER = "manifest.json"


def fish_dir() -> Path:
    """Where the shipped fish files are: the checkout's fishes/, else the codegen package's copy."""
    checkout = ROOT / "fishes"
    if checkout.is_dir() and (checkout / BUNDLED["werofi"]).is_file():
        return checkout
    spec = importlib.util.find_spec("codegen")
    if spec is not None and spec.origin is not None:
        return Path(spec.origin).parent / "fishes"
    return checkout


def fish_file(name_or_path: str | os.PathLike[str]) -> Path:
    """A shipped fish by name (``werofi``, ``robotshark``) or a description file; UsageError if neither."""
    text = str(name_or_path)
    if text in BUNDLED:
        return fish_dir() / BUNDLED[text]
    path = Path(text)
    if not path.is_file():
        known = ", ".join(BUNDLED)
        raise UsageError(f"--fish {text}: no such fish description file (or a shipped fish: {known})")
    return path


def _is_library_fish(data: bytes) -> bool:
    library = fish_dir() / BUNDLED["werofi"]
    return library.is_file() and library.read_bytes() == data


def fish_key(path: Path, effects: Sequence[Path] = ()) -> str:
    """Hash of what the fish's model is made from: the code generator, the effect files, the description."""
    digest = hashlib.sha256(model_key(effects).encode() + b"\0fish\0")
    digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def fish_model(
    path: str | os.PathLike[str], effects: Sequence[Path] = (), out: Path | None = None, quiet: bool = False
) -> Path:
    """The generated folder of the fish ``path`` describes (with ``effects``), deriving and compiling it on first use.

    ``out``: derive into this folder (created, or replaced if it holds an earlier derivation:
    its manifest.json) instead of the cache.
    """
    path = fish_file(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UsageError(f"--fish {path}: cannot be read ({exc.strerror})") from None
    if not effects and out is None and _is_library_fish(data):
        return generated_dir()
    final = Path(out) if out is not None else cache_root() / "fishes" / fish_key(path, effects)
    if out is not None or not (final / MARKER).is_file():
        _derive(path, effects, final, quiet, replace=out is not None)
    build(final, quiet=quiet)
    return final


def load_fish(path: str | os.PathLike[str], effects: Sequence[Path] = (), quiet: bool = False) -> CompiledModel:
    """The compiled model of the fish ``path`` describes (a shipped fish's name, or a file), loaded once per process."""
    return compiled(fish_model(path, effects, quiet=quiet))


def _derive(path: Path, effects: Sequence[Path], final: Path, quiet: bool, replace: bool) -> None:
    """Derive into ``final`` (model/extended.py's bounded child), replacing an earlier derivation when ``replace``."""
    if replace and final.exists() and any(final.iterdir()) and not (final / MARKER).is_file():
        raise UsageError(f"--out {final}: not empty and not a derived fish's folder; choose another")
    started = time.perf_counter()
    target = final.with_name(f".{final.name}.new") if replace else final
    if replace:
        shutil.rmtree(target, ignore_errors=True)
    derive_fish(path, effects, target, quiet)
    if replace:
        shutil.rmtree(final, ignore_errors=True)
        os.rename(target, final)
    if not quiet:  # said after the fact, so that a refused file is one line on stderr
        seconds = time.perf_counter() - started
        sys.stderr.write(f"werofi_cg: derived the fish of {path} in {seconds:.1f} s (once; cached in {final})\n")


__all__ = ["BUNDLED", "fish_dir", "fish_file", "fish_key", "fish_model", "load_fish"]
