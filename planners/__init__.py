"""Trajectory planners for excav-gym."""
