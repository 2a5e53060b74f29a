"""Diagnosis: where a fit fails, which effect is missing. Results are frozen dataclasses.

Where it fails (numpy and scipy only, no CasADi):
    residuals.py   ExperimentResidual, one experiment's residual: the input
    statistics.py  trends (linear_trend, heading_cosine), whiteness (Ljung-Box), segment
    tailbeat.py    the residual over the tail-beat phase and at its harmonics
    turns.py       turning radius and heading rate against simulated (fit_circle, turn)
    analysis.py    analyse: every test composed into a FailureAnalysis
    floor.py       the one rule for "above the noise floor"
Which effect is missing (needs the compiled model):
    ranking.py     score tests of every library effect at the fit (ScoreTest)
    refits.py      confirming refits and the diagnosis (diagnose)
    record.py      Diagnosis and RankingRow, the record itself (no CasADi)

Nothing here writes text or files: report/ does (sentences, figures, html, jsonify).
``python -m werofi_cg.diagnose`` runs the command line (``werofi_cg.cli.diagnose``).
"""
