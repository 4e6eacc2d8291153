"""Monkeypatch: optimizer-side soft unit translations u = t / sqrt(|t|^2 + eps^2)."""
import os
from functools import cached_property
import numpy as np
import excav_gym.rules as R
import planners.problem.samples as PS
EPS = float(os.environ.get("SOFT_EPS", "0"))
class SoftDig(R.DigSamples):
    @cached_property
    def t_unit(self):
        v = self.t
        n = np.linalg.norm(v, axis=-1)
        nu = np.sqrt(n * n + EPS * EPS)
        u = v / nu[:, None]
        eye = np.eye(2)
        d = eye[None] / nu[:, None, None] - v[:, :, None] * v[:, None, :] / (nu ** 3)[:, None, None]
        return u, n, d
if EPS > 0:
    PS.DigSamples = SoftDig
