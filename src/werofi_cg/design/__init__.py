"""Design the next experiment: the runs that would best tell a candidate effect from a re-tuning.

    gaits.py      the grid of gaits within MODEL.md Sec. 9, servo limits, each gait's Jacobian at the fit
    columns.py    J0 and each candidate's secant signature over any runs, at given baseline values
    criterion.py  noncentrality, detection probability and interval half-width over measured + planned runs
    plan.py       design(): the baseline, the candidates, the greedy T-optimal selection (Design)
    record.py     Design as design.json

Nothing here writes files except through report/ and the command line (``python -m werofi_cg.design``,
``werofi_cg.cli.design``).
"""
