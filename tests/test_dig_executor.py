"""The learned executor of trench cycles (issue 14): a dig policy trained in
``UR5Dig-v0`` digs each cycle instead of the planner + tracker
(:mod:`agents.dig_executor`, ``UR5TrenchEnv(executor=...)``,
``python -m agents.productivity --executor RUN_DIR``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import excav_gym  # noqa: F401
from agents.dig_executor import PolicyExecutor, load_executor


def test_planner_is_the_default_and_bad_specs_are_one_line(tmp_path, run_dir):
    assert load_executor(None) is None and load_executor("planner") is None
    for spec, needle in ((str(tmp_path), "no config.yaml"),
                         (f"{run_dir}:best.zip", "is unknown"),
                         (f"{run_dir}:warmstart_model.zip", "does not exist")):
        with pytest.raises(ValueError, match=needle) as err:
            load_executor(spec)
        assert "\n" not in str(err.value)


def test_a_policy_digs_a_cycle_and_the_volume_is_conserved(run_dir):
    ex = load_executor(str(run_dir))
    assert isinstance(ex, PolicyExecutor)
    env = gym.make("ExcavGym/UR5Trench-v0", terrain="flat:-0.1",
                   config={"objective": "length"}, executor=ex)
    u = env.unwrapped
    assert u.runner.executor is ex
    env.reset(seed=0)
    _, _, _, _, info = env.step(u.action_for(0.84, 3.0))
    cyc = u.last_cycle
    assert cyc.dig_steps > 0 and cyc.feasible  # a policy never refuses a dig
    assert 0.0 < cyc.plan_time_s <= cyc.decide_s <= cyc.wall_s
    assert info["volume_error"] <= 1e-9 and np.isfinite(info["cost"])
    env.close()


def test_the_expert_executor_times_its_decisions():
    env = gym.make("ExcavGym/UR5Trench-v0", terrain="flat:-0.1", config={"objective": "length"})
    u = env.unwrapped
    assert u.runner.executor is u.runner.expert
    env.reset(seed=0)
    env.step(u.action_for(0.84, 3.0))
    cyc = u.last_cycle
    assert 0.0 < cyc.plan_time_s <= cyc.decide_s <= cyc.wall_s
    env.close()


def test_productivity_cli_bad_executor(tmp_path, capsys):
    from agents.productivity import main

    assert main(["--executor", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--executor" in err and "\n" not in err
