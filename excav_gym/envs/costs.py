"""Per-step costs from the paper's eight rules (``excav_gym.rules.RULES``, nothing else).

The dig is the part of the tip path below the *reference* surface: the terrain at the
start of the episode, before any excavation (the surface the paper's rules, swept volume
and ``K_bf`` refer to). A sample is "in the soil" when its depth below that surface
exceeds ``RuleConfig.below_surface_eps``. At every control step, with the previous
sample ``s0`` and the current ``s1`` (tip ``p``, tip velocity ``v``, heading ``h``):

* **entry** (``s0`` out, ``s1`` in): rules 1, 2 and 6 on the surface crossing, found by
  linear interpolation of the depth between ``s0`` and ``s1``; the translation there is
  the step's displacement ``p1 - p0``, the heading the normalised interpolation. With
  the interpolated crossing rule 1 holds up to the surface's curvature within one step:
  a continuous motion always crosses the surface (evaluating it on ``s0`` instead would
  only measure how far the tip travels in 0.1 s).
* **in the soil** (``s0`` or ``s1`` in): rule 8 on the heading pair ``(h0, h1)``; rule 5 on
  ``s1`` when it is in the soil; rule 4 between the last in-soil translation and ``v1``.
  Translations are tip velocities; a sample slower than ``min_speed`` has no defined
  direction and is left out of rules 4 and 5.
* **exit** (``s0`` in, ``s1`` out): rules 1, 3 and 7 on the interpolated crossing.
* **end** (the episode ends with ``s1`` in the soil): rules 1, 3 and 7 on ``s1`` itself,
  so a dig that never comes out violates rule 1 by its depth.

``cost_ruleK = min(1, worst violation of rule K this step)`` (0 when not evaluated) and
``cost = sum_K cost_ruleK``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.rules import ENTRY_RULES, EXIT_RULES, RULES, DigSamples

RULE_NAMES: tuple[str, ...] = tuple(RULES)
"""``("rule1", ..., "rule8")``."""


class Sample(NamedTuple):
    """One time sample of the bucket in the digging plane.

    ``p`` tip ``(r, z)``, ``v`` tip velocity ``(r, z)`` (m/s), ``h`` unit heading,
    ``surface_z``/``slope`` the reference surface height (m) and ``dH/dr`` under the tip,
    ``depth = surface_z - z`` (m, > 0 below).
    """

    p: tuple[float, float]
    v: tuple[float, float]
    h: tuple[float, float]
    surface_z: float
    slope: float

    @property
    def depth(self) -> float:
        return self.surface_z - self.p[1]


class StepCosts(NamedTuple):
    """Costs of one step (``costs[k]`` for rule ``k + 1``) and the dig events."""

    costs: tuple[float, ...]
    entered: bool
    exited: bool
    in_soil: bool

    @property
    def total(self) -> float:
        return float(sum(self.costs))


def _samples(p, t, h, z, slope) -> DigSamples:
    return DigSamples(
        p=np.asarray(p, dtype=float),
        t=np.asarray(t, dtype=float),
        h=np.asarray(h, dtype=float),
        surface_z=np.asarray(z, dtype=float),
        surface_slope=np.asarray(slope, dtype=float),
    )


def _single(s: Sample, t: tuple[float, float]) -> DigSamples:
    """Both ends of the dig at one sample (for the end-point rules)."""
    return _samples([s.p, s.p], [t, t], [s.h, s.h], [s.surface_z] * 2, [s.slope] * 2)


def crossing(s0: Sample, s1: Sample, surface) -> Sample:
    """The surface crossing between ``s0`` and ``s1`` by linear interpolation of the
    depth; ``surface(r, z) -> (height, slope)`` re-evaluates the reference surface
    there. The translation is the displacement ``p1 - p0``."""
    d0, d1 = s0.depth, s1.depth
    lam = 0.5 if d0 == d1 else min(max(d0 / (d0 - d1), 0.0), 1.0)
    r = s0.p[0] + lam * (s1.p[0] - s0.p[0])
    z = s0.p[1] + lam * (s1.p[1] - s0.p[1])
    hr = s0.h[0] + lam * (s1.h[0] - s0.h[0])
    hz = s0.h[1] + lam * (s1.h[1] - s0.h[1])
    n = math.hypot(hr, hz) or 1.0
    sz, sl = surface(lam)
    return Sample((r, z), (s1.p[0] - s0.p[0], s1.p[1] - s0.p[1]), (hr / n, hz / n), sz, sl)


class DigCosts:
    """Tracks the dig and turns each step's samples into the eight rule costs."""

    def __init__(self, rules: RuleConfig, min_speed: float = 1e-3) -> None:
        self.cfg = rules
        self.min_speed = float(min_speed)
        self.eps = rules.below_surface_eps
        self.zero = (0.0,) * len(RULE_NAMES)
        self.reset(None)

    def reset(self, sample: Sample | None) -> None:
        self.prev = sample
        self.last_t: tuple[float, float] | None = None

    def in_soil(self, s: Sample) -> bool:
        return s.depth > self.eps

    def _eval(self, out: list[float], names: tuple[str, ...], s: DigSamples) -> None:
        cfg = self.cfg
        for name in names:
            worst = RULES[name](s, cfg, False).worst
            k = int(name[4:]) - 1
            if worst > out[k]:
                out[k] = min(1.0, worst)

    def step(self, s1: Sample, surface_at, final: bool = False) -> StepCosts:
        """Costs of the step from the previous sample to ``s1``.

        ``surface_at(lam) -> (height, slope)`` gives the reference surface at the point
        ``lam`` of the way from the previous tip to ``s1``'s (for the crossings);
        ``final`` marks the episode's last step.
        """
        s0, self.prev = self.prev, s1
        if s0 is None:
            raise RuntimeError("DigCosts.step before reset")
        in0, in1 = self.in_soil(s0), self.in_soil(s1)
        if not (in0 or in1):
            self.last_t = None
            return StepCosts(self.zero, False, False, False)
        out = [0.0] * len(RULE_NAMES)
        entered = in1 and not in0
        exited = in0 and not in1
        if entered:
            c = crossing(s0, s1, surface_at)
            self._eval(out, ENTRY_RULES, _single(c, c.v))
        # in the soil: rule 8 on the heading pair, rules 4 and 5 on the velocities
        fast = math.hypot(*s1.v) > self.min_speed
        t0 = self.last_t if self.last_t is not None else s1.v
        d = _samples(
            [s0.p, s1.p],
            [t0, s1.v],
            [s0.h, s1.h],
            # sample 0's rule 5 margin was taken at the previous step: mark it as on the
            # surface so that rule 5 only sees s1 (and only when s1 is in and fast)
            [s0.p[1], s1.surface_z if (in1 and fast) else s1.p[1]],
            [s0.slope, s1.slope],
        )
        names = ["rule8"]
        if in1 and fast:
            names.append("rule5")
            if self.last_t is not None:
                names.append("rule4")
            self.last_t = s1.v
        self._eval(out, tuple(names), d)
        if exited:
            x = crossing(s0, s1, surface_at)
            self._eval(out, EXIT_RULES, _single(x, x.v))
            self.last_t = None
        elif final and in1:
            t = s1.v if fast else (self.last_t or s1.v)
            self._eval(out, EXIT_RULES, _single(s1, t))
        return StepCosts(tuple(out), entered, exited, in1)
