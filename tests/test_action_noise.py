"""agents.action_noise: TD3's correlated exploration noise (stationary std, correlation,
reset, validation) and its selection from the training config."""

from __future__ import annotations

import numpy as np
import pytest

from agents.action_noise import CorrelatedActionNoise


def test_stationary_std_and_lag_one_correlation() -> None:
    noise = CorrelatedActionNoise(0.02 * np.ones(4), steps=50.0, seed=0)
    x = np.array([noise() for _ in range(200_000)])
    assert x.shape == (200_000, 4) and x.dtype == np.float32
    np.testing.assert_allclose(x.std(axis=0), 0.02, rtol=0.1)
    lag1 = np.mean([np.corrcoef(x[:-1, i], x[1:, i])[0, 1] for i in range(4)])
    assert lag1 == pytest.approx(np.exp(-1 / 50), abs=0.01)
    white = CorrelatedActionNoise(0.02 * np.ones(4), steps=1.0, seed=0)
    y = np.array([white() for _ in range(50_000)])
    assert np.corrcoef(y[:-1, 0], y[1:, 0])[0, 1] == pytest.approx(np.exp(-1), abs=0.03)


def test_reset_draws_a_fresh_state_and_seeds_repeat() -> None:
    a, b = (CorrelatedActionNoise(np.ones(2), 10.0, seed=3) for _ in range(2))
    assert np.array_equal([a() for _ in range(5)], [b() for _ in range(5)])
    before = a.state.copy()
    a.reset()
    assert not np.array_equal(a.state, before)


@pytest.mark.parametrize("steps, sigma", [(0.0, 1.0), (float("nan"), 1.0), (5.0, -1.0)])
def test_bad_settings_are_refused(steps, sigma) -> None:
    with pytest.raises(ValueError, match="correlated noise"):
        CorrelatedActionNoise(sigma * np.ones(2), steps)


def test_the_training_config_selects_the_noise() -> None:
    import gymnasium as gym
    from stable_baselines3.common.noise import NormalActionNoise

    import excav_gym  # noqa: F401
    from agents.algos import make_model
    from agents.config import TrainConfig

    with pytest.raises(ValueError, match="td3_noise_steps"):
        TrainConfig(td3_noise_steps=0.5)
    env = gym.make("ExcavGym/UR5Dig-v0")
    white = make_model("td3", env, 0, warm=True, noise=0.02)
    drift = make_model("td3", env, 0, warm=True, noise=0.02, noise_steps=50.0)
    env.close()
    assert isinstance(white.action_noise, NormalActionNoise)
    assert isinstance(drift.action_noise, CorrelatedActionNoise)
    assert drift.action_noise.steps == 50.0 and np.allclose(drift.action_noise.sigma, 0.02)
