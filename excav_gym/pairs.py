"""``stack2``: the last-axis pair ``(a, b)`` of two arrays, cheaper than ``np.stack`` for
the small batched 2-vectors of the planar kinematics and the rules (hot in the planner's
evaluations)."""

from __future__ import annotations

import numpy as np


def stack2(a, b) -> np.ndarray:
    """``np.stack([a, b], axis=-1)`` (float) for ``b`` of ``a``'s shape or broadcastable to it."""
    out = np.empty(np.shape(a) + (2,))
    out[..., 0] = a
    out[..., 1] = b
    return out
