"""The Gymnasium environment: config, observation, rewards, costs, task and the env."""

from excav_gym.envs.config import EnvConfig, RewardWeights, TaskConfig
from excav_gym.envs.dig_env import INFO_KEYS, UR5DigEnv

__all__ = ["INFO_KEYS", "EnvConfig", "RewardWeights", "TaskConfig", "UR5DigEnv"]
