"""Schedulers for ``ExcavGym/UR5Trench-v0``: the paper's procedure as a baseline policy.

:class:`PaperProcedure` (Section V-D): every dig asks for ``K_bf = 3`` ("conservatively")
and a time-optimal plan (the env's planner objective, ``"time"`` by default). The paper's
text does not say where each dig enters, so the entry rule implemented here is:

    the profile samples above ``target + tolerance`` form contiguous stretches along
    ``x``; take the stretch holding the highest sample; enter at that stretch's far end
    (largest ``x``: the dig pulls towards the robot, so that is where it starts), plus
    ``lead`` m (0.03: the bucket reaches full depth a few cm after entering), clipped
    into the env's entry range; but never nearer than ``region[0] + runway`` (0.2 m:
    0.6 m on the paper's region). A K_bf = 3 dig fills the bucket with about a third
    of what it sweeps and pushes the rest ahead, towards the robot, to where the bucket
    leaves the soil; entered 0.6 m out it leaves the soil at about 0.2 m, so the pushed
    soil lands beyond the region's near end, whereas an entry just past a near-end
    stretch (0.46-0.5 m) leaves the K_bf = 3 plan no runway: it goes deep close to
    the base (arm contact) or has no plan. ``runway=0`` is the plain far-end rule.

When a request ran no dig (infeasible: the profile did not change and nothing was
collected) the paper does not say what to do; here the next requests first lower
``K_bf`` along ``fallback_kbf`` (3 -> 2 -> 1: a nearly finished region has too little
soil above a reachable path for a 3-bucket swept volume) at the same entry, then shift
the entry by ``retry_offsets`` with ``K_bf = 3`` again. Every feasible request is
``K_bf = 3`` unless a fallback was needed; results report the requested ``K_bf``.

It acts on the observation only (the profile), so a learned scheduler sees the same.
"""

from __future__ import annotations

import numpy as np

from excav_gym.envs.trench_env import PROFILE_SCALE


class PaperProcedure:
    """SB3-style ``predict`` for one :class:`~excav_gym.envs.trench_env.UR5TrenchEnv`."""

    def __init__(self, env, kbf: float = 3.0, lead: float = 0.03, runway: float = 0.2,
                 retry_offsets: tuple[float, ...] = (0.03, -0.03, 0.06, -0.06, 0.09),
                 fallback_kbf: tuple[float, ...] = (2.0, 1.0)) -> None:
        self.env = env.unwrapped
        self.kbf, self.lead = float(kbf), float(lead)
        self.runway = float(runway)
        self.retry_offsets = tuple(retry_offsets)
        self.fallback_kbf = tuple(fallback_kbf)
        self._last: np.ndarray | None = None
        self._retry = 0

    def entry(self, obs: np.ndarray) -> float:
        """The entry ``x`` (m) of the rule above for observation ``obs``."""
        cfg = self.env.cfg
        xs = self.env.region.sample_x
        prof = np.asarray(obs, dtype=float)[: len(xs)] * PROFILE_SCALE
        above = prof > cfg.tolerance
        if not above.any():
            return float(xs[-1])
        k = int(np.argmax(np.where(above, prof, -np.inf)))
        end = k
        while end + 1 < len(xs) and above[end + 1]:
            end += 1
        half = 0.5 * (xs[1] - xs[0])
        x = max(xs[end] + half + self.lead, cfg.region[0] + self.runway)
        return float(np.clip(x, *cfg.entry_range))

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        n = len(self.env.region.sample_x)
        if obs[n + 1] == 0.0:  # no cycle done yet: a new episode
            self._last, self._retry = None, 0
        failed = (self._last is not None and obs[n + 2] == 0.0
                  and np.array_equal(obs[:n], self._last[:n]))
        self._retry = self._retry + 1 if failed else 0
        self._last = obs.copy()
        off, kbf = 0.0, self.kbf
        m = len(self.fallback_kbf)
        if 0 < self._retry <= m:
            kbf = self.fallback_kbf[self._retry - 1]
        elif self._retry > m:
            off = self.retry_offsets[(self._retry - m - 1) % len(self.retry_offsets)]
        return self.env.action_for(self.entry(obs) + off, kbf)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(obs)
        if obs.ndim == 2:
            return np.stack([self.act(o) for o in obs]), state
        return self.act(obs), state


__all__ = ["PaperProcedure"]
