"""Where a dense check fails, as optimizer samples (the exchange step of a semi-infinite
program).

The optimizer enforces the path constraints on a finite set of samples; the dense check
judges :data:`~planners.problem.samples.DENSE_SAMPLES` uniform ones. When a solution passes
its own samples but not the dense check, :func:`violating_fractions` names the dense times
where a constraint with a place along the path fails (the per-sample and pairwise rules 4,
5, 8, the joint rates, the clearance: :meth:`Constraint.sample_margins`), with their
neighbours, as segment fractions ``(seg, tau)`` of the solution's own intervals. The
one-stage planner re-solves with those samples added to its own, instead of doubling the
samples of every segment.
"""

from __future__ import annotations

import numpy as np

from planners.problem.constraints import CONSTRAINTS
from planners.problem.samples import DenseSamples, dense_times
from planners.problem.setting import Setting
from planners.result import Sampler
from planners.spline import fractions_at_times

MAX_NEW = 24
"""At most this many samples per refinement (spread evenly over the failing ones)."""
REFINE_ROUNDS = 4
"""Re-solves after a solve whose dense check failed, each with the failing samples added
(the one-stage planner and the two-stage baseline's path stage alike)."""

def violating_samples(setting: Setting, sampler: Sampler, duration: float,
                      skip: tuple[str, ...] = ()) -> np.ndarray:
    """Times (s) where located constraints fail on the dense samples: for each run of
    consecutive failing samples, its first, middle and last sample (``setting``: the
    margin-free check setting; ``skip``: names of constraints not to look at). Not every failing sample: a pairwise rule's tolerance is
    per pair, so samples at the dense spacing would demand a sharper turn than the check."""
    t = dense_times(duration)
    q, qd, qdd = sampler(t)
    s = DenseSamples(setting, q[:, 1:4], qd[:, 1:4], qdd[:, 1:4])
    bad = np.zeros(len(t), dtype=bool)
    for c in CONSTRAINTS:
        if c.name in skip:
            continue
        margins = c.sample_margins(s, setting)
        if margins is not None:
            bad |= margins < -c.tol
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        return t[:0]
    cuts = np.flatnonzero(np.diff(idx) > 1) + 1
    picks = [[r[0], r[len(r) // 2], r[-1]] for r in np.split(idx, cuts)]
    return t[np.unique(np.concatenate(picks))]


def violating_fractions(
    setting: Setting, sampler: Sampler, dt: np.ndarray, max_new: int = MAX_NEW,
    skip: tuple[str, ...] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`violating_samples` of the spline with intervals ``dt [n]`` (s) as fractions
    ``(seg, tau)`` of its segments, at most ``max_new`` of them (empty: none located)."""
    t = violating_samples(setting, sampler, float(np.sum(dt)), skip)
    if t.size > max_new:
        t = t[np.linspace(0, t.size - 1, max_new).round().astype(int)]
    return fractions_at_times(dt, t)
