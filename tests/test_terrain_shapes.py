"""Terrain families (excav_gym.terrain_shapes): shapes, specs, family draws, the config and
the evaluation's held-out-shapes rows."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import excav_gym  # noqa: F401
from excav_gym import terrain_shapes as ts
from excav_gym.terrain import WORKSPACE, parse_spec


def _at(hm, x, y):
    return float(hm.height(np.array([x]), np.array([y]))[0])


def test_mound_peak_and_footprint() -> None:
    hm = ts.mound(0.03, 0.1)
    assert _at(hm, ts.CENTRE_X, 0.0) == pytest.approx(ts.BASE_Z + 0.03)
    assert _at(hm, ts.CENTRE_X + 0.12, 0.0) == pytest.approx(ts.BASE_Z)
    assert _at(hm, ts.CENTRE_X + 0.05, 0.0) == pytest.approx(ts.BASE_Z + 0.015)


def test_trench_flat_bottom_and_rim() -> None:
    hm = ts.trench(0.02, 0.1)
    for dx in (-0.03, 0.0, 0.03):  # inside the half width 0.05 minus the 0.02 m wall
        assert _at(hm, ts.CENTRE_X + dx, 0.1) == pytest.approx(ts.BASE_Z - 0.02)
    assert _at(hm, ts.CENTRE_X + 0.2, 0.0) == pytest.approx(ts.BASE_Z)
    assert _at(hm, ts.CENTRE_X - 0.2, 0.0) == pytest.approx(ts.BASE_Z)


def test_step_and_tilt_and_waves() -> None:
    hm = ts.step(0.02)
    assert _at(hm, 0.3, 0.0) == pytest.approx(ts.BASE_Z, abs=1e-9)
    assert _at(hm, 1.0, 0.0) == pytest.approx(ts.BASE_Z + 0.02, abs=1e-9)
    t = ts.tilt(8.0)
    assert (_at(t, 0.6, 0.2) - _at(t, 0.6, -0.2)) / 0.4 == pytest.approx(math.tan(math.radians(8)))
    assert _at(t, 0.3, 0.1) == pytest.approx(_at(t, 0.9, 0.1))
    w = ts.waves(0.01, 0.4)
    assert w.heights.max() - ts.BASE_Z == pytest.approx(0.01, abs=1e-3)


def test_bumps_seeded() -> None:
    a, b, c = ts.bumps(3), ts.bumps(3), ts.bumps(4)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert np.abs(a.heights - ts.BASE_Z).max() > 0.005


@pytest.mark.parametrize("spec", ["mound:0.03:0.1", "trench:0.02:0.1", "step:-0.02", "bumps:7",
                                  "tilt:-6", "waves:0.01:0.3"])
def test_shape_specs_parse_on_the_workspace(spec: str) -> None:
    hm = parse_spec(spec)
    assert hm.heights.shape == WORKSPACE.shape and hm.origin == WORKSPACE.origin
    kind, _, rest = spec.partition(":")
    fn, _, types = ts.SHAPE_SPECS[kind]
    np.testing.assert_array_equal(hm.heights, fn(*(t(v) for t, v in
                                                   zip(types, rest.split(":"), strict=True))).heights)


@pytest.mark.parametrize("spec", ["mound:0.03", "mound:a:0.1", "trench:0.02:-1", "bumps:-1",
                                  "tilt:50", "step:nan"])
def test_bad_shape_specs(spec: str) -> None:
    with pytest.raises(ValueError, match="terrain spec"):
        parse_spec(spec)


def test_families_disjoint_and_seeded() -> None:
    assert not set(ts.WIDE) & set(ts.HELDOUT_SHAPES)
    assert set(ts.HELDOUT_SHAPES) == {"mound", "trench", "step", "bumps", "tilt", "steep"}
    seen = {m: set() for m in ("wide", "heldout")}
    for m in seen:
        for i in range(60):
            kind, hm = ts.draw(m, np.random.default_rng(i))
            k2, hm2 = ts.draw(m, np.random.default_rng(i))
            assert kind == k2 and np.array_equal(hm.heights, hm2.heights)
            seen[m].add(kind)
    assert seen["wide"] == set(ts.WIDE) and seen["heldout"] == set(ts.HELDOUT_SHAPES)


def test_steep_is_steeper_than_any_training_slope() -> None:
    for i in range(30):
        kind, hm = ts.draw("steep", np.random.default_rng(i))
        deg = math.degrees(math.atan(abs(hm.heights[1, 0] - hm.heights[0, 0]) / hm.resolution))
        assert kind == "steep" and 14.0 - 1e-6 <= deg <= 20.0 + 1e-6
        kind, hm = ts.draw("wide", np.random.default_rng(i))
        if kind == "slope":
            deg = math.degrees(math.atan(abs(hm.heights[1, 0] - hm.heights[0, 0]) / hm.resolution))
            assert deg <= 12.0 + 1e-6


@pytest.mark.parametrize("mode", ["wide", "heldout", "mound", "tilt"])
def test_env_draws_family(mode: str) -> None:
    env = gym.make("ExcavGym/UR5Dig-v0", terrain=mode)
    kinds = set()
    for s in range(8):
        _, info = env.reset(seed=s)
        kinds.add(info["terrain_kind"])
    env.close()
    fam = ts.FAMILIES[mode]
    assert kinds <= set(fam) and (len(kinds) > 1 or len(fam) == 1)


def test_config_and_held_out_marks() -> None:
    from agents.config import EvalConfig, TrainConfig
    from agents.envs import is_held_out, terrain_kwargs

    cfg = TrainConfig(train_terrains=("wide",), eval=EvalConfig(terrains=("flat", "random",
                                                                          "mound")))
    assert cfg.held_out == ("mound",)
    assert TrainConfig().held_out == ()  # the default trains on wide, which draws random
    for bad in (("heldout",), ("mound",), ("wide", "flat")):
        with pytest.raises(ValueError):
            TrainConfig(train_terrains=bad)
    assert is_held_out("steep", ("flat", "slope")) and not is_held_out("waves", ("wide",))
    assert terrain_kwargs(("mound",))["terrain"] == "mound"
    with pytest.raises(ValueError):
        terrain_kwargs(("mound", "flat"))


class _Still:
    def act(self, obs, new_episode=False):
        return np.zeros(4, dtype=np.float32)


def test_evaluation_has_held_out_shape_rows() -> None:
    from agents.envs import make_env
    from agents.evaluate import evaluate_agents

    env_for = lambda kind: make_env((kind,))  # noqa: E731
    res = evaluate_agents({"still": (lambda env: _Still(), env_for)}, ("flat", "mound", "step"),
                          1, 100_000, ("flat", "slope"), progress=False)
    rows = {r["terrain"]: r for r in res["rows"]}
    assert set(rows) == {"flat", "mound", "step", "held-out shapes", "all"}
    assert rows["held-out shapes"]["episodes"] == 2 and rows["held-out shapes"]["held_out"]
    assert rows["mound"]["held_out"] and not rows["flat"]["held_out"]


def test_starts_on_steep_terrain_are_clear_of_the_arm_links() -> None:
    """A steep slope rising towards the robot can bury the upper arm, which the clearance
    spheres do not cover: every drawn start must pass PyBullet's own contact query (task
    100008 started with the upper arm in the slope and ended at step 1 for every agent)."""
    env = gym.make("ExcavGym/UR5Dig-v0", terrain="steep")
    u = env.unwrapped
    try:
        for seed in (100008, 100019, 100000):
            env.reset(seed=seed)
            assert u.sim.arm_terrain_contacts(links=tuple(u.sim.link_boxes())) == ()
            _, _, term, _, info = env.step(np.zeros(4))
            assert info["terminated_reason"] != "arm_contact"
        # a start inside the slope is refused with the reason, not run
        env.reset(seed=100008)
        buried = np.array([0.0, -0.972, 1.885, 2.875])  # the old draw of task 100008
        with pytest.raises(ValueError, match="not clear of the terrain"):
            env.reset(seed=100008, options={"q0": buried})
    finally:
        env.close()
