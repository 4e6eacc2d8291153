"""excav-gym: learning and planning autonomous excavation with a UR5 + bucket.

Importing the package registers the Gymnasium environment ids (``ExcavGym/UR5Dig-v0``,
``ExcavGym/UR5Trench-v0``): at once if gymnasium is loaded, else as soon as it is imported
(an import hook), so that code using only the domain core never loads gymnasium.
The domain core (terrain, plane, swept volume, rules, kinematics) is importable without
PyBullet.
"""

import sys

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


class _RegisterAfterGymnasium:
    """Import hook: registers the ids once ``gymnasium`` has been imported, so that
    ``import excav_gym`` alone (the planner's command line) does not pay for gymnasium."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)  # the other finders (editable installs too)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            _register_envs()

        spec.loader.exec_module = exec_then_register
        return spec


if "gymnasium" in sys.modules:
    _register_envs()
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())
