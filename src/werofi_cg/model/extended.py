"""Models extended by a user's effect files (``--effects DIR``), derived once and cached.

An effect file is Python code: deriving a model with it imports it, and whatever its
module code does runs with the user's rights, as with any plugin. Load only effect files
you trust.

The derivation needs SymPy, which the runtime never imports: it runs ``python -m
codegen --out ... --effects DIR ...`` in a child process (through the small runner
below). The result, a generated folder like the repository's ``generated/``, is cached
under ``cache_root()/models/<key>/``, where the key hashes the code generator's sources,
the pinned SymPy/CasADi versions it records, and the names and bytes of every effect
file. A later run with the same files finds it at once; an edited effect file or code
generator gives a new key, never a stale model.

The child is bounded: it dies with this process (PR_SET_PDEATHSIG), and it is killed
after ``limits.DERIVE_SECONDS`` (300 s by default; WEROFI_MAX_DERIVE_SECONDS raises it).
The runner marks on stderr when it begins and ends importing each effect file, so that an
effect file that ends the process at import (``sys.exit``, ``os._exit``), raises there
something codegen does not catch, or never returns (``while True: pass``) is named in
the one-line error.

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

from werofi_cg import limits
from werofi_cg.errors import UsageError
from werofi_cg.model.build import build, cache_root

MARKER = "manifest.json"
BEGIN, END = "werofi-derive: importing ", "werofi-derive: imported "

# The child: dies with its parent, marks each effect file's import, names one that ends the process.
RUNNER = r"""
import ctypes, ctypes.util, os, signal, sys
parent = int(sys.argv[1])
try:
    ctypes.CDLL(ctypes.util.find_library("c") or None).prctl(1, int(signal.SIGKILL), 0, 0, 0)
except (OSError, AttributeError):
    pass
if os.getppid() != parent:
    os._exit(1)
files = set(sys.argv[2].split(os.pathsep))
begun, ended = [], set()

def mark(text):
    sys.stderr.write(text + "\n")
    sys.stderr.flush()

def on_return(frame, event, arg):
    code = frame.f_code
    if event == "return" and code.co_name == "<module>" and code.co_filename == begun[-1]:
        sys.setprofile(None)
        ended.add(begun[-1])
        mark(END_MARK + begun[-1])

def audit(event, args):
    if event == "exec" and getattr(args[0], "co_filename", None) in files:
        begun.append(args[0].co_filename)
        mark(BEGIN_MARK + begun[-1])
        sys.setprofile(on_return)

sys.addaudithook(audit)
from codegen.__main__ import main
try:
    code = main(sys.argv[3:])
except BaseException as exc:
    what = f"sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else type(exc).__name__
    tb, where = exc.__traceback__, None
    while tb is not None:  # the innermost frame of an effect file is where it happened
        if tb.tb_frame.f_code.co_filename in files:
            where = (tb.tb_frame.f_code.co_filename, tb.tb_lineno, tb.tb_frame.f_code.co_name)
        tb = tb.tb_next
    if where is None:
        raise
    at = "at import" if where[2] == "<module>" else f"in {where[2]}()"
    mark(f"codegen: error: {where[0]} line {where[1]}: ends the derivation {at} ({what}); "
         "an effect file may only define its effect")
    os._exit(2)
sys.exit(code)
""".replace("BEGIN_MARK", repr(BEGIN)).replace("END_MARK", repr(END))


def effect_files(folders: Sequence[Path]) -> list[Path]:
    """The effect files of ``folders`` in load order; a one-line error for a folder that is not one."""
    files: list[Path] = []
    seen: dict[Path, Path] = {}
    for folder in folders:
        folder = Path(folder)
        if not folder.is_dir():
            raise UsageError(f"--effects {folder}: not a folder of effect files")
        same = seen.setdefault(folder.resolve(), folder)
        if same is not folder:
            raise UsageError(f"--effects {folder}: given twice (as {same} before); give each folder once")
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
    """Hash of what the extended model is made from: the code generator and the effect files."""
    digest = hashlib.sha256()
    root = _codegen_root()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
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


def _reason(stderr: str, returncode: int, files: list[Path]) -> str:
    """The one line that says why the child failed, naming the effect file where it can."""
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error: " in ln]
    if errors:
        return errors[-1].split("error: ", 1)[-1]
    begun = [ln[len(BEGIN) :] for ln in lines if ln.startswith(BEGIN)]
    ended = {ln[len(END) :] for ln in lines if ln.startswith(END)}
    open_ = [f for f in begun if f not in ended]
    if open_:
        return f"{open_[-1]}: ends the derivation at import (the process exited with code {returncode})"
    if returncode == 0:
        return "the derivation ended without writing the model (does an effect file end the process, os._exit?)"
    return lines[-1] if lines else f"exit code {returncode}"


def _derive(folders: Sequence[Path], files: list[Path], final: Path, quiet: bool) -> None:
    final.parent.mkdir(parents=True, exist_ok=True)
    timeout = limits.DERIVE_SECONDS.value()
    if not quiet:
        names = ", ".join(p.stem for p in files)
        sys.stderr.write(f"werofi_cg: deriving the model with {names} (once; cached in {final}) ...\n")
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}."))
    try:
        # The paths as codegen imports them: the resolved folder joined with each file's name.
        watched = os.pathsep.join(str(Path(f).resolve() / p.name) for f in folders for p in effect_files([f]))
        cmd = [sys.executable, "-c", RUNNER, str(os.getpid()), watched, "--out", str(tmp)]
        for folder in folders:
            cmd += ["--effects", str(Path(folder).resolve())]
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(_codegen_root().parent), *filter(None, [env.get("PYTHONPATH")])])
        env.pop("WEROFI_EXTRA_EFFECTS", None)  # the folders given are the whole story
        child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            _, stderr = child.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            child.kill()
            _, stderr = child.communicate()
            begun = [ln[len(BEGIN) :] for ln in stderr.splitlines() if ln.startswith(BEGIN)]
            ended = {ln[len(END) :] for ln in stderr.splitlines() if ln.startswith(END)}
            stuck = [f for f in begun if f not in ended]
            what = f"{stuck[-1]} did not finish importing (an endless loop at import?)" if stuck else "it was stopped"
            raise UsageError(
                f"--effects: the derivation took over {limits.hours(timeout)}; {what}; set "
                f"{limits.DERIVE_SECONDS.variable}={2 * timeout:.0f} to allow more"
            ) from None
        finally:
            if child.poll() is None:  # an interrupt of this process: the child goes with it
                child.kill()
                child.wait()
        if child.returncode != 0 or not (tmp / MARKER).is_file():
            raise UsageError(f"--effects: {_reason(stderr, child.returncode, files)}")
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / MARKER).is_file():  # not a lost race: a real failure
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
