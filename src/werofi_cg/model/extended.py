"""Models extended by a user's effect files (``--effects DIR``), derived once and cached.

The derivation needs SymPy, which the runtime never imports: it runs ``python -m
codegen --out ... --effects DIR ...`` in a child process. The result, a generated
folder like the repository's ``generated/``, is cached under
``cache_root()/models/<key>/``, where the key hashes the code generator's sources, the
pinned SymPy/CasADi versions it records, and the names and bytes of every effect file.
A later run with the same files finds it at once; an edited effect file or code
generator gives a new key, never a stale model.

The derivation writes into a private temporary folder that is renamed into place when
complete, so two processes deriving the same model at once cannot corrupt the cache: the
first rename wins and the other's copy (identical, the output is reproducible) is
dropped.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from werofi_cg.errors import UsageError
from werofi_cg.model.build import build, cache_root

MARKER = "manifest.json"


def effect_files(folders: Sequence[Path]) -> list[Path]:
    """The effect files of ``folders`` in load order; a one-line error for a folder that is not one."""
    files: list[Path] = []
    for folder in folders:
        folder = Path(folder)
        if not folder.is_dir():
            raise UsageError(f"--effects {folder}: not a folder of effect files")
        found = sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))
        if not found:
            raise UsageError(f"--effects {folder}: holds no effect file (*.py)")
        files.extend(found)
    return files


def _codegen_root() -> Path:
    spec = importlib.util.find_spec("codegen")
    if spec is None or spec.origin is None:
        raise UsageError(
            "--effects needs the derivation (SymPy and the codegen package): pip install 'werofi_cg[codegen]'"
        )
    return Path(spec.origin).parent


def model_key(folders: Sequence[Path]) -> str:
    """Hash of what the extended model is made from: the code generator (with the library fish's file) and the
    effect files."""
    digest = hashlib.sha256()
    root = _codegen_root()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    # The library fish's description is the generator's input too (a checkout's fishes/, a wheel's codegen/fishes/).
    for fish in (root.parent / "fishes" / "werofi.toml", root / "fishes" / "werofi.toml"):
        if fish.is_file():
            digest.update(b"fish\0" + fish.read_bytes())
            break
    for path in effect_files(folders):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def extended_model(folders: Sequence[Path], quiet: bool = False) -> Path:
    """The generated folder of the library plus the effects in ``folders``, deriving and compiling it on first use."""
    files = effect_files(folders)
    key = model_key(folders)
    final = cache_root() / "models" / key
    if not (final / MARKER).is_file():
        _derive(folders, files, final, quiet)
    build(final, quiet=quiet)
    return final


def _derive(folders: Sequence[Path], files: list[Path], final: Path, quiet: bool) -> None:
    final.parent.mkdir(parents=True, exist_ok=True)
    if not quiet:
        names = ", ".join(p.stem for p in files)
        sys.stderr.write(f"werofi_cg: deriving the model with {names} (once; cached in {final}) ...\n")
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}."))
    try:
        cmd = [sys.executable, "-m", "codegen", "--out", str(tmp)]
        for folder in folders:
            cmd += ["--effects", str(Path(folder).resolve())]
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(_codegen_root().parent), *filter(None, [env.get("PYTHONPATH")])])
        env.pop("WEROFI_EXTRA_EFFECTS", None)  # the folders given are the whole story
        done = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if done.returncode != 0:
            lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
            reason = lines[-1] if lines else f"exit code {done.returncode}"
            reason = reason.split("error: ", 1)[-1]
            raise UsageError(f"--effects: {reason}")
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / MARKER).is_file():  # not a lost race: a real failure
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
