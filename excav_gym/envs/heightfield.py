"""The PyBullet heightfield kept in step with the soil heights, lazily.

Rewriting the heightfield costs milliseconds, and it only serves arm-contact queries,
ray queries and rendering (the bucket-soil contact is the soil model), so
:class:`LazyHeightfield` collects the grid boxes the soil changed (:meth:`mark`) and
writes right before one of those needs it (:meth:`sync`); for a contact query only when
the soil changed under the links being queried.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from excav_gym.bullet_sim import BulletSim

Box = tuple[int, int, int, int]
"""A grid box ``(i0, i1, j0, j1)``: rows ``i0:i1``, columns ``j0:j1``."""


class LazyHeightfield:
    """The heights last written to ``sim`` and the box where the soil may differ.

    ``tol`` (m): :meth:`sync` rewrites only when a height differs by more than this.
    """

    def __init__(self, sim: BulletSim, tol: float) -> None:
        self.sim, self.tol = sim, float(tol)
        self.written = np.array(sim.terrain)
        self.box: Box | None = None

    def mark_all(self) -> None:
        """The whole grid may differ (a new episode)."""
        nx, ny = self.written.shape
        self.box = (0, nx, 0, ny)

    def mark(self, box: Box) -> None:
        """The soil changed inside ``box``."""
        b = self.box
        self.box = (
            box
            if b is None
            else (min(b[0], box[0]), max(b[1], box[1]), min(b[2], box[2]), max(b[3], box[3]))
        )

    def sync(self, heights: np.ndarray, force: bool = False,
             boxes: Iterable[Box] | None = None) -> None:
        """Write ``heights`` (m, the soil's) when they differ from the written ones by more
        than ``tol`` (any difference when ``force``), looking only inside ``boxes`` when
        given."""
        b = self.box
        if b is None:
            return
        new, old = heights, self.written
        diff = 0.0
        for i0, i1, j0, j1 in [b] if boxes is None else boxes:
            i0, i1, j0, j1 = max(i0, b[0]), min(i1, b[1]), max(j0, b[2]), min(j1, b[3])
            if i0 < i1 and j0 < j1:
                diff = max(diff, float(np.max(np.abs(new[i0:i1, j0:j1] - old[i0:i1, j0:j1]))))
        if diff > (0.0 if force else self.tol):
            self.sim.set_terrain(new)
            old[...] = new
            self.box = None
        elif diff == 0.0 and boxes is None:
            self.box = None
