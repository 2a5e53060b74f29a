"""design.png: the predicted detection probability of each candidate against the number of runs added
(for baseline coefficients, their predicted 95% half-width, on a log scale).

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
    coefficients = record.get("kind") == "coefficients"
    for name in record["candidates"]:
        preds = [record["now"][name]] + [r["predictions"][name] for r in runs]
        y = [p["half_width"][name] if coefficients else p["detection_probability"] for p in preds]
        ax.plot(x, y, "o-", label=name)
    if coefficients:
        ax.set_yscale("log")
    else:
        ax.axhline(0.9, color="0.5", ls="--", lw=0.8, label="distinguishable (0.9)")
        ax.set_ylim(-0.02, 1.02)
    labels = ["now"] + [
        f"+{k}\n{r['frequency_hz']:g} Hz\n{100 * r['amplitude_m']:g} cm\nb {r['bias_rad']:g}"
        for k, r in enumerate(runs, start=1)
    ]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_xlabel("suggested runs added, in order", fontsize=9)
    ax.set_ylabel("predicted 95% half-width" if coefficients else "predicted detection probability", fontsize=9)
    ax.legend(fontsize=7, loc="best" if coefficients else "lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
