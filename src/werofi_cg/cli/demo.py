"""``make demo``: the main job on the bundled demo data, end to end.

1. Simulates the paper's turn (2 Hz, 8.5 cm, b = 0.47 rad) with Table III and plots it
   (DIR/turn.png), next to the paper's 0.2905 m/s.
2. Identifies the eight parameters on the bundled demo set (nine straight runs, two
   held out; it hides a water current the paper's model lacks) and writes the fit
   report into DIR (fit.json, plots), as ``python -m werofi_cg.identify --out DIR``.
3. Diagnoses that fit (``python -m werofi_cg.diagnose --fit DIR/fit.json``): where it
   fails, which effect of the library explains it, confirmed by a refit
   (DIR/diagnosis.html, diagnosis.json).
"""

from __future__ import annotations

from pathlib import Path

from werofi_cg.cli.common import Parser
from werofi_cg.errors import UsageError
from werofi_cg.outputs import check_folder, claim


def plot_turn(path: Path) -> str:
    """Simulate the paper's turn, plot it into ``path``; the line to print."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from werofi_cg.model.simulation import simulate

    swim = simulate(frequency=2.0, amplitude=0.085, bias=0.47, duration=40.0)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    ax1.plot(swim.t, swim.speed, lw=1)
    ax1.axhline(swim.U, color="C1", ls="--", label=f"steady U = {swim.U:.4f} m/s")
    ax1.axhline(0.2905, color="0.4", ls=":", label="paper, simulated: 0.2905 m/s")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("resultant speed of the head CM [m/s]")
    ax1.legend()
    ax1.set_title("Paper's turn (2 Hz, 8.5 cm, b = 0.47 rad), Table III parameters")
    ax2.plot(swim.x, swim.y, lw=1)
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title(f"trajectory, turning radius {swim.turning_radius:.2f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return (
        f"paper's turn with Table III: U = {swim.U:.4f} m/s (paper: 0.2905 m/s simulated, 0.2916 measured), "
        f"turning radius {swim.turning_radius:.2f} m -> {path}"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the demo; returns the exit code (errors raise, see :func:`werofi_cg.cli.common.run`)."""
    ap = Parser(prog="python -m werofi_cg.demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)")
    args = ap.parse_args(argv)
    if not args.out.strip():
        raise UsageError("--out '': empty path; name a folder")
    out = Path(args.out)
    if not out.parent.exists():
        out.parent.mkdir(parents=True)  # out/ of `make demo` on a fresh clone
    check_folder(out)
    # The demo's folder is its own: re-running it replaces its results (and only them).
    with claim(out, "demo", force=True, expected=["turn.png"]) as claimed:
        line = plot_turn(claimed.staging / "turn.png").replace(str(claimed.staging), str(out))
        claimed.publish()
    print(line)
    from werofi_cg.cli import diagnose, identify

    code = identify.main(["--out", str(out), "--force"])
    if code:
        return code
    print("\ndiagnosing the fit (python -m werofi_cg.diagnose --fit ...):")
    return diagnose.main(["--fit", str(out / "fit.json"), "--out", str(out), "--force", "--top", "1"])
