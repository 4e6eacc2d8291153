"""Configuration: the validators, the one loader, TrainConfig's env/expert sections and
the shipped default.yaml."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import ExpertConfig, TrainConfig, dump, load
from excav_gym import validate as v
from excav_gym.config import BucketGeometry, RobotConfig
from excav_gym.config_loader import from_dict, merge, to_dict
from excav_gym.envs.config import EnvConfig, TaskConfig

SHIPPED = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"


# --------------------------------------------------------------------- validate
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: v.finite("a.x", math.nan), "a.x=nan is invalid: it must be a finite number"),
        (lambda: v.finite("a.x", "1"), "a.x='1' is invalid: it must be a finite number"),
        (lambda: v.positive("lr", 0), "lr=0 is invalid: it must be a finite number > 0"),
        (lambda: v.positive("lr", True), "lr=True is invalid: it must be a finite number > 0"),
        (lambda: v.nonneg("c", -1.0), "c=-1.0 is invalid: it must be a finite number >= 0"),
        (lambda: v.nonneg("c", math.inf), "c=inf is invalid"),
        (lambda: v.int_min("n", 0, 1), "n=0 is invalid: it must be an integer >= 1"),
        (lambda: v.int_min("n", 2.0, 1), "n=2.0 is invalid: it must be an integer >= 1"),
        (lambda: v.int_min("n", True, 0), "n=True is invalid"),
        (lambda: v.int_min("n", -1, 0, "a seed >= 0"), "n=-1 is invalid: it must be a seed >= 0"),
        (lambda: v.interval("p", 1.5, 0, 1), r"p=1.5 is invalid: it must be in \[0, 1\]"),
        (lambda: v.interval("p", 0.0, 0, 2, lo_open=True), r"p=0.0 is invalid: it must be in \(0, 2\]"),
        (lambda: v.interval("p", 0.5, 0, 0.5, hi_open=True), r"in \[0, 0.5\)"),
        (lambda: v.pair("r", (1.0, 0.0)), r"r=\(1.0, 0.0\) is invalid: it must be a pair"),
        (lambda: v.pair("r", (0.0, 0.5), 0.1, 1.0), "0.1 <= a <= b <= 1"),
        (lambda: v.pair("r", (0.0,)), r"r=\(0.0,\) is invalid"),
        (lambda: v.one_of("mode", "x", ("dense", "sparse")), "mode='x' is invalid; allowed: dense, sparse"),
        (lambda: v.distinct_subset("k", ["flat", "flat"], ("flat", "slope")), "k=\\['flat', 'flat'\\]"),
        (lambda: v.distinct_subset("k", [], ("flat",)), "non-empty list of distinct values from flat"),
    ],
)
def test_validators_name_the_field_the_value_and_what_is_allowed(call, message):
    with pytest.raises(ValueError, match=message) as err:
        call()
    assert "\n" not in str(err.value)


def test_validators_return_what_passes():
    assert v.finite("x", np.float32(1.5)) == 1.5 and v.positive("x", 2) == 2.0
    assert v.nonneg("x", 0) == 0.0 and v.int_min("x", 3, 1) == 3
    assert v.interval("x", 1, 0, 1) == 1.0 and v.pair("x", [0, 1]) == (0.0, 1.0)
    assert v.one_of("x", "q", {"q": 1, "dq_da": 2}) == "q"
    assert v.distinct_subset("x", ["slope", "flat"], ("flat", "slope")) == ("slope", "flat")
    assert not v.is_real(True) and not v.is_finite(np.bool_(True)) and v.is_finite(np.int64(3))


# --------------------------------------------------------------------- loader
def test_loader_builds_nested_frozen_dataclasses_and_rejects_unknown_keys():
    cfg = from_dict(EnvConfig, {"task": {"start_x": [0.6, 0.7], "min_fill": 1},
                                "robot": {"bucket": {"width": 0.1}}, "horizon": 20})
    assert cfg.task == TaskConfig(start_x=(0.6, 0.7), min_fill=1.0)
    assert isinstance(cfg.task.min_fill, float) and cfg.robot.bucket == BucketGeometry(width=0.1)
    assert from_dict(EnvConfig, None) == EnvConfig() == from_dict(EnvConfig, {"task": None})
    assert from_dict(EnvConfig, {"robot": RobotConfig(velocity_cap=0.5)}).robot.velocity_cap == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.horizon = 5  # type: ignore[misc]
    with pytest.raises(ValueError, match="unknown key 'task.bogus' for TaskConfig; allowed: ") as e:
        from_dict(EnvConfig, {"task": {"bogus": 1}})
    assert "start_x" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="task must be a mapping, not 3"):
        from_dict(EnvConfig, {"task": 3})
    with pytest.raises(ValueError, match="start_x"):
        from_dict(EnvConfig, {"task": {"start_x": [0.9, 0.5]}})
    assert merge({"a": {"b": 1, "c": 2}}, {"a": {"c": 3}, "d": 4}) == {"a": {"b": 1, "c": 3}, "d": 4}


def test_train_config_holds_typed_env_and_expert_sections(tmp_path):
    cfg = TrainConfig()
    assert isinstance(cfg.expert, ExpertConfig) and cfg.expert == ExpertConfig()
    assert cfg.env == EnvConfig()  # what gym.make("ExcavGym/UR5Dig-v0") builds
    with pytest.raises(ValueError, match="expert must be a ExpertConfig, not dict"):
        TrainConfig(expert={})  # type: ignore[arg-type]
    p = tmp_path / "c.yaml"
    p.write_text("expert: {kp: 3}\nenv: {horizon: 40, task: {swing: [-0.1, 0.1]}}\n")
    c = load(p)
    assert c.expert == ExpertConfig(kp=3.0) and c.env.horizon == 40
    assert c.env.task.swing == (-0.1, 0.1) and c.env.robot == EnvConfig().robot
    assert from_dict(TrainConfig, yaml.safe_load(dump(c))) == c  # the run folder's form
    for text, match in [("env: {task: {bogus: 1}}\n", "unknown key 'env.task.bogus'"),
                        ("env: {substeps: 0}\n", "substeps=0 is invalid"),
                        ("expert: {speed_frac: 2}\n", "expert.speed_frac=2.0 is invalid")]:
        p.write_text(text)
        with pytest.raises(ValueError, match=match):
            load(p)


def test_shipped_default_yaml_is_the_defaults_with_env_and_expert():
    data = yaml.safe_load(SHIPPED.read_text())
    assert data["env"] == to_dict(EnvConfig()) and data["expert"] == to_dict(ExpertConfig())
    assert load(SHIPPED) == TrainConfig()
    assert from_dict(TrainConfig, to_dict(TrainConfig())) == TrainConfig()


# --------------------------------------------------------------------- env from config
def _rollout(env, seed: int, steps: int = 3) -> list:
    obs, info = env.reset(seed=seed)
    out = [obs, info["terrain_kind"]]
    for a in np.linspace(-0.5, 0.5, steps * 4).reshape(steps, 4):
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        out += [obs, r, term, trunc]
    env.close()
    return out


@pytest.mark.parametrize("kinds", [("flat",), ("flat", "random")])
def test_env_built_from_the_default_env_config_is_todays_env(kinds):
    from agents.envs import EnvFactory

    a = _rollout(EnvFactory(kinds)(), 3)
    b = _rollout(EnvFactory(kinds, env=EnvConfig())(), 3)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_env_config_reaches_the_env():
    from agents.envs import EnvFactory

    cfg = from_dict(EnvConfig, {"horizon": 20, "task": {"start_x": [0.6, 0.6]}})
    env = EnvFactory(("flat", "slope"), env=cfg)()
    assert env.spec.max_episode_steps == 20
    u = env.unwrapped
    assert u.cfg.horizon == 20 and u.cfg.task.start_x == (0.6, 0.6)
    assert u.cfg.task.terrain_weights == (1.0, 1.0, 0.0)  # the kinds drawn
    env.close()
