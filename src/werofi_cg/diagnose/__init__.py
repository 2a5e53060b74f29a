"""Diagnosis: where a fit fails (failure tests, turns), which effect is missing (ranking, refits).

``python -m werofi_cg.diagnose`` runs the command line (``werofi_cg.cli.diagnose``).
"""
