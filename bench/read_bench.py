"""``python -m bench.read_bench``: what reading a track costs per row, the basis of werofi_cg.limits' row bound.

Writes a t,x,y CSV of N rows (default 1e6, a 17-minute run at 1 kHz), reads it twice with
the data reader (measurements/tracks.read_csv) and prints the seconds and the peak
memory (tracemalloc) per data row. limits.ROW_READ_S and limits.ROW_BYTES are these
numbers, rounded up, so that the message refusing a CSV says what reading it would take.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from werofi_cg.measurements.tracks import read_csv


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.read_bench", description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    n = ap.parse_args().rows
    t = np.arange(n) / 1000.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "track.csv"
        body = "\n".join(f"{a:.4f},{-0.15 * a:.6f},{0.002 * np.sin(6 * a):.6f}" for a in t)
        path.write_text("t,x,y\n" + body + "\n")
        times = []
        for _ in range(2):
            start = time.perf_counter()
            read_csv(path, path.name)
            times.append(time.perf_counter() - start)
        tracemalloc.start()
        read_csv(path, path.name)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    print(f"read_csv: {min(times) / n * 1e6:.2f} us and {peak / n:.0f} bytes (peak) per row, {n} rows of t,x,y")


if __name__ == "__main__":
    main()
