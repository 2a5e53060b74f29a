"""``python -m werofi_cg.build`` (``make build``): compile generated/ into the shared library."""

from __future__ import annotations

import sys

from werofi_cg.model.build import build


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = build(force="--force" in argv)
    print(f"built {path}")
    return 0
