"""Speed maps and sweeps: every gait of a grid until its steady speed settles, on any executor.

``grid`` (axes and gaits), ``gait`` (one gait until settled), ``executor`` (serial,
local processes, Dask), ``rows`` (the appended, resumable CSV), ``run`` (a sweep from
start or resume to the sorted rows), ``measured`` (a data set's steady speeds). The
command line is ``python -m werofi_cg.sweep`` (werofi_cg.cli.sweep).
"""
