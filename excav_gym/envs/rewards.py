"""Reward terms of the digging task; each one is reported as ``info["reward_<name>"]``.

With weights ``w`` (:class:`~excav_gym.envs.config.RewardWeights`), target band
``[lo, hi]`` and ``K_bf`` before/after the step ``k0``/``k1``::

    progress = w.progress * (min(k1, hi) - min(k0, hi))        dense shaping to the band
    overfill = -w.overfill * (max(k1 - hi, 0) - max(k0 - hi, 0))   digging past hi
    success  = w.success    on the successful termination
    failure  = -w.failure   on an unsuccessful termination
    time     = -w.time      every step
    effort   = -w.effort * sum(action ** 2)
    cost     = -w.cost * info["cost"]                    (``cost_as_penalty``)

The progress and overfill terms telescope: over an episode they sum to
``w.progress * min(K_bf, hi) - w.overfill * max(K_bf - hi, 0)``.
"""

from __future__ import annotations

from excav_gym.envs.config import RewardWeights

TERMS: tuple[str, ...] = ("progress", "overfill", "success", "failure", "time", "effort", "cost")
"""Names of the reward terms (``info`` keys are ``reward_<name>``)."""

INFO_KEYS: tuple[str, ...] = tuple(f"reward_{t}" for t in TERMS)


def reward_terms(
    w: RewardWeights,
    kbf_before: float,
    kbf_after: float,
    hi: float,
    effort: float,
    cost: float,
    success: bool,
    failure: bool,
) -> dict[str, float]:
    """The reward terms of one step, keyed ``reward_<name>``; the reward is their sum."""
    return {
        "reward_progress": w.progress * (min(kbf_after, hi) - min(kbf_before, hi)),
        "reward_overfill": -w.overfill * (max(kbf_after - hi, 0.0) - max(kbf_before - hi, 0.0)),
        "reward_success": w.success if success else 0.0,
        "reward_failure": -w.failure if failure else 0.0,
        "reward_time": -w.time,
        "reward_effort": -w.effort * effort,
        "reward_cost": -w.cost * cost,
    }


def zero_terms() -> dict[str, float]:
    """All terms at zero (the reset ``info``)."""
    return dict.fromkeys(INFO_KEYS, 0.0)
