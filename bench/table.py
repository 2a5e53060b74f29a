"""The bench's output table: one row per measurement, next to its baseline and the ratio."""

from __future__ import annotations

from bench.timing import fmt_ratio, fmt_time

Row = tuple[str, str, str, str, str, str]
BLANK: Row = ("", "", "", "", "", "")
HEAD: Row = ("measurement", "werofi_cg", "(min)", "baseline / reference (median)", "ratio", "target")


def row(label: str, median: float, minimum: float | None, reference: str, ratio: float | None, target: str = "") -> Row:
    return (
        label,
        fmt_time(median),
        "" if minimum is None else fmt_time(minimum),
        reference,
        "" if ratio is None else fmt_ratio(ratio),
        target,
    )


def table(rows: list[tuple[str, ...]], head: tuple[str, ...] = HEAD, right: tuple[int, ...] = (4,)) -> str:
    """Rows as aligned columns; the columns in ``right`` are right-justified, a row with no label is blank."""
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    line = "  ".join("-" * w for w in widths)

    def fmt(r: tuple[str, ...]) -> str:
        cells = zip(r, widths, strict=True)
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(cells)).rstrip()

    return "\n".join([fmt(head), line, *(fmt(r) if r[0] else "" for r in rows)])


def yes(ok: bool) -> str:
    return "met" if ok else "NOT met"
