"""The sweep on Dask: a 2-worker LocalCluster gives the serial run's rows file, bit for bit."""

from __future__ import annotations

import pytest

pytest.importorskip("distributed")

from werofi_cg.sweep.executor import DaskExecutor, SerialExecutor  # noqa: E402
from werofi_cg.sweep.gait import GaitSettings  # noqa: E402
from werofi_cg.sweep.grid import make_grid  # noqa: E402
from werofi_cg.sweep.run import hold_folder, run_sweep  # noqa: E402


def test_local_cluster_equals_serial(tmp_path):
    grid = make_grid("3:5:5", "0.055,0.09", "0,0.3")[0]
    settings = GaitSettings(max_duration=12.0)
    serial, dask = tmp_path / "serial", tmp_path / "dask"
    with hold_folder(serial):
        run_sweep(grid, settings, SerialExecutor(), serial, progress=None)
    executor = DaskExecutor("local:2")
    try:
        assert executor.workers == 2
        with hold_folder(dask):
            # Tiny tasks, so that both workers get several and the rows arrive out of order.
            run_sweep(grid, settings, executor, dask, task_seconds=1e-9, progress=None)
    finally:
        executor.close()
    text = (serial / "rows.csv").read_bytes()
    assert text.count(b"\n") == len(grid) + 1
    assert (dask / "rows.csv").read_bytes() == text
