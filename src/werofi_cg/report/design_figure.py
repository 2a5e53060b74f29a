"""design.png: the predicted detection probability of each candidate against the number of runs added.

A bare matplotlib Figure with its own Agg canvas (no pyplot state), written atomically. Point 0
is the data as it is; point k adds the first k suggested runs. The dashed line is the 0.9 a
diagnosis calls distinguishable.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from werofi_cg.outputs import atomic_path


def design_figure(record: dict[str, Any], path: Path) -> Path:
    """Write the predicted detection per candidate (design.json's ``now`` and ``runs``) to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    runs = record["runs"]
    x = list(range(len(runs) + 1))
    for effect in record["candidates"]:
        y = [record["now"][effect]["detection_probability"]]
        y += [r["predictions"][effect]["detection_probability"] for r in runs]
        ax.plot(x, y, "o-", label=effect)
    ax.axhline(0.9, color="0.5", ls="--", lw=0.8, label="distinguishable (0.9)")
    labels = ["now"] + [
        f"+{k}\n{r['frequency_hz']:g} Hz\n{100 * r['amplitude_m']:g} cm\nb {r['bias_rad']:g}"
        for k, r in enumerate(runs, start=1)
    ]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("suggested runs added, in order", fontsize=9)
    ax.set_ylabel("predicted detection probability", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
