"""Benchmarks of the compiled model (``python -m bench``, ``make bench``); see bench/__main__.py."""

import importlib.util
import sys
from pathlib import Path

# `make bench` runs the venv's python from the repo root; when the package is not pip-installed
# (`pip install -e .` skipped) the runtime still has to be importable, so fall back to src/.
if importlib.util.find_spec("werofi_cg") is None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
