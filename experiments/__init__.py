"""Experiments above the library: sweeps, aggregation, plots and tables."""
