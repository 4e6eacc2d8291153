"""The Gymnasium environment: config, observation, rewards, costs, task and the env."""

from excav_gym.envs.config import EnvConfig, RewardWeights, TaskConfig
from excav_gym.envs.dig_env import INFO_KEYS, UR5DigEnv
from excav_gym.envs.observation import Observation
from excav_gym.envs.task import TERMINATION_REASONS

__all__ = [
    "INFO_KEYS",
    "TERMINATION_REASONS",
    "EnvConfig",
    "Observation",
    "RewardWeights",
    "TaskConfig",
    "UR5DigEnv",
]
