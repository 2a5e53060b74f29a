"""Identification (Eq. 22): prepared runs, the problem, its solvers (trust region, Ipopt), uncertainty.

``python -m werofi_cg.identify`` runs the command line (``werofi_cg.cli.identify``).
"""
