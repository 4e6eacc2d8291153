"""excav-gym: learning and planning autonomous excavation with a UR5 + bucket.

Importing the package registers the Gymnasium environment ids (``ExcavGym/UR5Dig-v0``,
``ExcavGym/UR5Trench-v0``).
The domain core (terrain, plane, swept volume, rules, kinematics) is importable without
PyBullet.
"""

__version__ = "0.1.0"


def _register_envs() -> None:
    """Register every environment id from one table (string entry points: importing
    ``excav_gym`` does not import PyBullet)."""
    from gymnasium.envs.registration import register, registry

    variants: tuple[tuple[str, dict], ...] = (
        ("ExcavGym/UR5Dig-v0", {}),
        ("ExcavGym/UR5DigFlat-v0", {"terrain": "flat"}),
        ("ExcavGym/UR5DigSlope-v0", {"terrain": "slope"}),
        ("ExcavGym/UR5DigRandom-v0", {"terrain": "random"}),
        ("ExcavGym/UR5DigSparse-v0", {"reward_mode": "sparse"}),
    )
    for env_id, kwargs in variants:
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="excav_gym.envs.dig_env:UR5DigEnv",
                max_episode_steps=150,
                kwargs=kwargs,
            )
    if "ExcavGym/UR5Trench-v0" not in registry:  # one step = one dig cycle (issue 14)
        register(id="ExcavGym/UR5Trench-v0",
                 entry_point="excav_gym.envs.trench_env:UR5TrenchEnv")


_register_envs()
