"""Design the next experiment: the runs that would best tell a candidate effect from a re-tuning,
or determine a baseline coefficient the data leave open.

    gaits.py      the grid of gaits within MODEL.md Sec. 9, servo limits, each gait's Jacobian at the fit
    columns.py    J0 and each candidate's secant signature over any runs, at given baseline values
    criterion.py  noncentrality, detection probability and interval half-width over measured + planned runs
    plan.py       design(): the baseline, the candidates, the greedy T-optimal selection (Design)
    coefficients.py  the D_s-optimal selection for baseline coefficients (``--candidates c_f3``)
    record.py     Design as design.json

Nothing here writes files except through report/ and the command line (``python -m werofi_cg.design``,
``werofi_cg.cli.design``).
"""
