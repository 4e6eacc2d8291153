"""Shared test fixtures."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    """A dig run folder (``config.yaml`` of the defaults) with an untrained TD3 model as
    ``final_model.zip``: what the scripts that load a ``train.py`` run read."""
    import gymnasium as gym
    from stable_baselines3 import TD3

    import excav_gym  # noqa: F401  (registers the environments)
    from agents.config import TrainConfig, dump

    d = tmp_path_factory.mktemp("digrun")
    (d / "config.yaml").write_text(dump(TrainConfig()))
    env = gym.make("ExcavGym/UR5Dig-v0")
    TD3("MlpPolicy", env, seed=0, learning_starts=0).save(d / "final_model.zip")
    env.close()
    return d
