"""Monkeypatch: extra optimizer samples near both ends (ENDS=0.05,0.1 fractions)."""
import os
import numpy as np
import planners.problem.nlp as N
import planners.problem.samples as PS
ENDS = [float(v) for v in os.environ.get("ENDS", "").split(",") if v]
orig = PS.optimizer_fractions
def fr(n, per_segment, extra=None):
    if not ENDS:
        return orig(n, per_segment) if extra is None else orig(n, per_segment, extra)
    e = (np.array([0] * len(ENDS) + [n - 1] * len(ENDS)), np.array(ENDS + [1 - v for v in ENDS]))
    seg2, tau2 = orig(n, per_segment, e if extra is None else (np.concatenate([extra[0], e[0]]), np.concatenate([extra[1], e[1]])))
    return seg2, tau2
N.optimizer_fractions = fr
