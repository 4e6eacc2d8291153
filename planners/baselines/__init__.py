"""Baselines of the paper's experiments: the three-phase and the two-stage methods."""
