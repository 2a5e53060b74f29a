"""Benchmarks of the compiled model (``python -m bench``, ``make bench``); see bench/__main__.py."""
