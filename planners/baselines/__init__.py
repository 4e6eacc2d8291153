"""Baselines of the paper's experiments: the three-phase and the two-stage methods.

``three_phase`` (grid search over penetrate-drag-curl paths) and ``two_stage`` (a
feasible path, then its time-optimal timing by toppra). They are registered, with the
one-stage method, in :data:`planners.methods.METHODS`; importing this package imports
neither (``two_stage`` needs the optional ``toppra``). No baseline imports the one-stage
method; ``planners.two_stage_length`` (its minimum-length path, then ``two_stage``'s
timing) joins the two.
"""
