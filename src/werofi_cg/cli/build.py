"""``python -m werofi_cg.build`` (``make build``): compile generated/ into the shared library."""

from __future__ import annotations

from werofi_cg.cli.common import Parser
from werofi_cg.model.build import build


def main(argv: list[str] | None = None) -> int:
    ap = Parser(
        prog="python -m werofi_cg.build",
        description="Compile generated/ with gcc into the library the runtime loads (skipped when a library "
        "for exactly this C source exists: its name carries the source's hash).",
    )
    ap.add_argument("--force", action="store_true", help="compile even when the library exists")
    args = ap.parse_args(argv)
    print(f"built {build(force=args.force)}")
    return 0
