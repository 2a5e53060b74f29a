"""The sweep's figures (the paper's Fig. 7 and Fig. 8) and its markdown table.

Fig. 7: the steady speed U over frequency x amplitude as a heatmap, one panel per bias,
with each measured experiment drawn on the same colour scale where its gait lies.
Fig. 8: the swimming number Sw = U / (f L) against f, one line per amplitude, with the
paper's two measured Sw values named in Sec. V (0.34 at 1 Hz and 9 cm; 1.04 BL/s, i.e.
Sw 0.21, at 5 Hz and 9 cm) and the measured experiments. Unsettled gaits are drawn as
open markers and crossed cells: they are shown, not dropped. Bare Figures on their own
Agg canvas (no pyplot state), written atomically.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.outputs import write_atomic
from werofi_cg.sweep.gait import Row
from werofi_cg.sweep.measured import MeasuredPoint

#: The paper's measured swimming numbers quoted in Sec. V: (f [Hz], a [m]) -> Sw.
PAPER_SW = {(1.0, 0.09): 0.34, (5.0, 0.09): 1.04 / 5.0}


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    return write_atomic(path, buf.getvalue())


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges centred on the grid values (a unit-width cell for a single value)."""
    v = np.asarray(sorted(values), dtype=float)
    if len(v) == 1:
        w = 0.5 * abs(v[0]) or 0.5
        return np.array([v[0] - w / 2, v[0] + w / 2])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _biases(rows: Sequence[Row]) -> list[float]:
    return sorted({r.b for r in rows})


def _panels(fig: Any, n: int) -> list[Any]:
    cols = min(n, 3)
    return [fig.add_subplot(math.ceil(n / cols), cols, k + 1) for k in range(n)]


def speed_map(rows: Sequence[Row], measured: Sequence[MeasuredPoint], path: Path) -> Path:
    """Fig. 7: U over f x a (cm), one heatmap per bias, measured points on the same colour scale."""
    from matplotlib.colors import Normalize

    biases = _biases(rows)
    freqs, amps = sorted({r.f for r in rows}), sorted({r.a for r in rows})
    values = [r.U for r in rows if math.isfinite(r.U)] + [m.U for m in measured if math.isfinite(m.U)]
    norm = Normalize(min(values, default=0.0), max(values, default=1.0))
    cols = min(len(biases), 3)
    fig = _figure(6.2 * cols, 4.6 * math.ceil(len(biases) / cols))
    for ax, bias in zip(_panels(fig, len(biases)), biases):
        grid = np.full((len(amps), len(freqs)), np.nan)
        for r in rows:
            if r.b == bias:
                grid[amps.index(r.a), freqs.index(r.f)] = r.U
        mesh = ax.pcolormesh(_edges(freqs), 100 * _edges(amps), grid, cmap="viridis", norm=norm, shading="flat")
        small = len(freqs) * len(amps) <= 120
        for r in (r for r in rows if r.b == bias):
            if not r.settled:
                ax.plot(r.f, 100 * r.a, "x", color="red", ms=9, mew=2)
            if small and math.isfinite(r.U):
                shade = "white" if norm(r.U) < 0.6 else "black"
                ax.text(r.f, 100 * r.a, f"{r.U:.3f}", ha="center", va="center", fontsize=6.5, color=shade)
        pts = [m for m in measured if math.isclose(m.b, bias, abs_tol=1e-9) and math.isfinite(m.U)]
        if pts:
            ax.scatter(
                [m.f for m in pts],
                [100 * m.a for m in pts],
                c=[m.U for m in pts],
                cmap="viridis",
                norm=norm,
                s=70,
                edgecolors="red",
                linewidths=1.5,
                label="measured",
                zorder=3,
            )
            ax.legend(loc="upper left", fontsize=8)
        ax.set_xlabel("frequency f [Hz]")
        ax.set_ylabel("tail-tip amplitude a [cm]")
        ax.set_title(f"b = {bias:g} rad" + ("; x: not settled" if any(not r.settled for r in rows) else ""))
        fig.colorbar(mesh, ax=ax, label="steady speed U [m/s]")
    return _save(fig, path, "Steady speed over frequency and amplitude (cf. paper Fig. 7)")


def swimming_number(rows: Sequence[Row], measured: Sequence[MeasuredPoint], path: Path) -> Path:
    """Fig. 8: Sw against f, one line per amplitude (one panel per bias), the paper's quoted values beside."""
    biases = _biases(rows)
    amps = sorted({r.a for r in rows})
    cols = min(len(biases), 3)
    fig = _figure(6.4 * cols, 4.4 * math.ceil(len(biases) / cols))
    for ax, bias in zip(_panels(fig, len(biases)), biases):
        for k, amp in enumerate(amps):
            line = sorted((r for r in rows if r.b == bias and r.a == amp), key=lambda r: r.f)
            color = f"C{k % 10}"
            ax.plot([r.f for r in line], [r.Sw for r in line], "-o", color=color, ms=4, label=f"a = {100 * amp:g} cm")
            open_ = [r for r in line if not r.settled]
            if open_:
                ax.plot([r.f for r in open_], [r.Sw for r in open_], "o", mfc="white", color=color, ms=7)
        if bias == 0:
            fs, sws = zip(*((f, sw) for (f, _), sw in PAPER_SW.items()))
            ax.plot(fs, sws, "k*", ms=12, label="paper, measured (Sec. V), 9 cm")
        pts = [m for m in measured if math.isclose(m.b, bias, abs_tol=1e-9) and math.isfinite(m.Sw)]
        if pts:
            ax.plot([m.f for m in pts], [m.Sw for m in pts], "D", color="red", mfc="none", ms=7, label="measured")
        ax.set_xlabel("frequency f [Hz]")
        ax.set_ylabel("swimming number Sw = U / (f L)")
        ax.set_title(f"b = {bias:g} rad" + ("; open: not settled" if any(not r.settled for r in rows) else ""))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, path, "Swimming number against frequency (cf. paper Fig. 8)")


def markdown_table(rows: Sequence[Row]) -> str:
    """U [m/s] and Sw per frequency (rows) and amplitude (columns), one table per bias; * marks unsettled."""
    out = []
    for bias in _biases(rows):
        amps = sorted({r.a for r in rows if r.b == bias})
        freqs = sorted({r.f for r in rows if r.b == bias})
        cell = {(r.f, r.a): r for r in rows if r.b == bias}
        out.append(f"b = {bias:g} rad: U [m/s] / Sw (* = not settled)\n")
        out.append("| f [Hz] | " + " | ".join(f"a = {100 * a:g} cm" for a in amps) + " |")
        out.append("|---|" + "---|" * len(amps))
        for f in freqs:
            cells = []
            for a in amps:
                r = cell.get((f, a))
                cells.append("" if r is None else f"{r.U:.4f} / {r.Sw:.3f}" + ("" if r.settled else "*"))
            out.append(f"| {f:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


__all__ = ["PAPER_SW", "markdown_table", "speed_map", "swimming_number"]
