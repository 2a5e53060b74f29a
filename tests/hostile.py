"""What the hostile-input tests share: running a command as a user does, and a fingerprint of every file.

Each case runs the command line as a subprocess (``python -m werofi_cg.<command>``) in a
work folder that holds the output folder and a sentinel folder beside it; afterwards the
fingerprint of the whole work folder (every file's SHA-256, every link's target, every
folder, never following a link or opening a FIFO) must be what it was, unless the case
says which files a successful run adds.
"""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = {"c_m": 0.1, "c_f0": 0.1, "c_f12": 0.3, "c_f3": 0.5, "c_d0": 2.0, "c_d12": 5.0, "c_d3": 1.0, "K_s": 1.5}
#: Five of the eight fixed: an identify run of the two-run set then takes seconds.
QUICK_FIT = [a for n in ("c_f0", "c_f12", "c_f3", "c_d12", "c_d3") for a in ("--fix", f"{n}={BASELINE[n]}")]


def snapshot(*roots: Path) -> dict[str, str]:
    """Every entry under ``roots`` (hidden ones too) with what it is: a file's hash, a link's target, a folder."""
    out: dict[str, str] = {}
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            for name in dirnames + filenames:
                path = os.path.join(dirpath, name)
                mode = os.lstat(path).st_mode
                if stat.S_ISLNK(mode):
                    out[path] = "link -> " + os.readlink(path)
                elif stat.S_ISDIR(mode):
                    out[path] = "folder"
                elif stat.S_ISREG(mode):
                    out[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
                else:
                    out[path] = f"special {stat.S_IFMT(mode)}"
            dirnames[:] = [d for d in dirnames if not os.path.islink(os.path.join(dirpath, d))]
    return out


def cli(
    command: str, *args: str, env: dict[str, str] | None = None, timeout: float = 120, **kw
) -> subprocess.CompletedProcess:
    """``python -m werofi_cg.<command> args`` as a user runs it; stdout and stderr captured as text."""
    full = dict(os.environ, **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", f"werofi_cg.{command}", *args],
        cwd=kw.pop("cwd", ROOT),
        capture_output=True,
        text=True,
        env=full,
        timeout=timeout,
        **kw,
    )


def popen(command: str, *args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", f"werofi_cg.{command}", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def assert_refused(done: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit code 2, one line on stderr holding every fragment, no traceback; returns the line."""
    err = done.stderr.strip()
    assert done.returncode == 2, (done.returncode, done.stderr[-3000:])
    assert "Traceback" not in done.stderr and len(err.splitlines()) == 1, done.stderr[-3000:]
    for fragment in fragments:
        assert fragment in err, err
    return err


def warnings_in(done: subprocess.CompletedProcess) -> list[str]:
    return [line for line in done.stderr.splitlines() if "warning" in line]


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


__all__ = ["BASELINE", "QUICK_FIT", "ROOT", "assert_refused", "cli", "popen", "sha256", "snapshot", "warnings_in"]
