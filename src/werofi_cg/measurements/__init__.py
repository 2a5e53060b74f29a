"""Measurements: the DATA.md reader (manifest and CSV), the speed estimator, synthetic data sets."""
