"""The Lagrangian learner (agents.lagrangian): dual steps, the callback on VecEnvs, the
adaptive wrapper, the config/CLI switch and a tiny train.py run."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from agents.lagrangian import CostProbe, LagrangeMultiplier, dual_step
from excav_gym.wrappers import AdaptiveCostPenalty


class CostEnv(gym.Env):
    """Reward 1, ``info["cost"] = cost`` every step, episodes of 5 steps."""

    observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, cost: float):
        self.cost, self.t = cost, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {"cost": 0.0}

    def step(self, action):
        self.t += 1
        return np.zeros(2, np.float32), 1.0, self.t >= 5, False, {"cost": self.cost}


def test_dual_step() -> None:
    assert dual_step(1.0, 0.3, 0.05, 10.0) == pytest.approx(3.5)
    assert dual_step(1.0, 0.0, 0.05, 10.0) == pytest.approx(0.5)
    assert dual_step(0.2, 0.0, 0.05, 10.0) == 0.0
    assert dual_step(99.0, 1.0, 0.05, 10.0, lam_max=100.0) == 100.0


def test_adaptive_wrapper_penalises_with_the_set_multiplier() -> None:
    env = AdaptiveCostPenalty(CostEnv(0.2), 1.0)
    env.reset(seed=0)
    _, r, *_, info = env.step(np.zeros(1))
    assert r == pytest.approx(1.0 - 0.2) and info["cost_lambda"] == 1.0
    env.set_lambda(3.0)
    _, r, *_, info = env.step(np.zeros(1))
    assert r == pytest.approx(1.0 - 0.6) and info["cost_penalty"] == pytest.approx(0.6)
    with pytest.raises(ValueError):
        env.set_lambda(-1.0)


def _learn(tmp_path, cost: float, lam0: float, vec: str = "dummy", probe=None):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [lambda: Monitor(AdaptiveCostPenalty(CostEnv(cost), lam0))] * 2
    venv = DummyVecEnv(fns) if vec == "dummy" else SubprocVecEnv(fns, start_method="fork")
    model = PPO("MlpPolicy", venv, n_steps=20, batch_size=20, n_epochs=1, seed=0,
                policy_kwargs={"net_arch": [8]})
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    cb = LagrangeMultiplier(lam0, budget=0.5, lr=0.5, update_episodes=2, lam_max=50.0,
                            path=tmp_path / "lagrangian.json", probe=probe)
    model.learn(total_timesteps=200, callback=cb)
    lams = venv.env_method("get_lambda")
    venv.close()
    return cb, lams


@pytest.mark.parametrize("vec", ["dummy", "subproc"])
def test_multiplier_rises_when_cost_exceeds_budget(tmp_path, vec) -> None:
    # 5 steps x 0.2 = 1.0 per episode > budget 0.5: +0.25 per update
    cb, lams = _learn(tmp_path, 0.2, 1.0, vec)
    hist = json.loads((tmp_path / "lagrangian.json").read_text())
    assert len(hist) >= 5 and all(h["episode_cost"] == pytest.approx(1.0) for h in hist)
    assert np.all(np.diff([h["lambda"] for h in hist]) > 0)
    assert cb.lam == pytest.approx(1.0 + 0.25 * len(hist))
    assert lams == [pytest.approx(cb.lam)] * 2  # every env holds the callback's multiplier
    rows = list(csv.DictReader((tmp_path / "log" / "progress.csv").open()))
    logged = [float(r["lagrangian/lambda"]) for r in rows if r.get("lagrangian/lambda")]
    assert logged and logged[-1] <= cb.lam and all(r.get("lagrangian/episode_cost") is not None
                                                   for r in rows)


def test_multiplier_falls_to_zero_when_cost_is_under_budget(tmp_path) -> None:
    cb, lams = _learn(tmp_path, 0.0, 2.0)  # cost 0 < 0.5: -0.25 per update, floored at 0
    hist = [h["lambda"] for h in json.loads((tmp_path / "lagrangian.json").read_text())]
    assert hist[0] == pytest.approx(1.75) and hist[-1] == 0.0 and min(hist) == 0.0
    assert cb.lam == 0.0 and lams == [0.0, 0.0]


class ActionCostEnv(CostEnv):
    """Cost ``|action|`` per step: zero for the deterministic policy's zero action only."""

    def __init__(self):
        super().__init__(0.0)
        self.seeds = []

    def reset(self, *, seed=None, options=None):
        self.seeds.append(seed)
        return super().reset(seed=seed, options=options)

    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        return obs, r, term, trunc, {"cost": float(abs(np.asarray(action).ravel()[0]))}


class ZeroModel:
    def predict(self, obs, deterministic=False):
        assert deterministic
        return np.zeros(1, np.float32), None


def test_cost_probe_runs_noise_free_episodes_on_fresh_seeds() -> None:
    env = ActionCostEnv()
    probe = CostProbe(lambda: env, episodes=3, seed=100)
    assert probe(ZeroModel()) == (0.0, 15)
    assert probe(ZeroModel()) == (0.0, 15)
    assert env.seeds == [100, 101, 102, 103, 104, 105]
    with pytest.raises(ValueError, match="probe episodes"):
        CostProbe(lambda: env, episodes=0, seed=0)


def test_probe_cost_drives_the_multiplier_not_the_training_cost(tmp_path) -> None:
    # training episodes cost 1.0 > budget 0.5; the probe (deterministic episodes) costs 0:
    # the multiplier falls, and the probe's env steps are counted apart
    probe = CostProbe(lambda: CostEnv(0.0), episodes=2, seed=0)
    cb, lams = _learn(tmp_path, 0.2, 2.0, probe=probe)
    hist = json.loads((tmp_path / "lagrangian.json").read_text())
    assert hist and all(h["episode_cost"] == 0.0 for h in hist)
    assert all(h["training_episode_cost"] == pytest.approx(1.0) for h in hist)
    assert [h["probe_steps"] for h in hist] == [10 * (k + 1) for k in range(len(hist))]
    assert hist[0]["lambda"] == pytest.approx(1.75) and cb.lam < 2.0
    assert probe.next_seed == 2 * len(hist)
    resumed = LagrangeMultiplier(1.0, 0.5, 0.5, path=tmp_path / "lagrangian.json",
                                 probe=CostProbe(lambda: CostEnv(0.0), 2, 0))
    assert resumed.probe.next_seed == 2 * len(hist) and resumed.probe_steps == hist[-1]["probe_steps"]


def test_resumed_callback_starts_from_its_last_multiplier(tmp_path) -> None:
    (tmp_path / "lagrangian.json").write_text(json.dumps([{"steps": 10, "episode_cost": 1.0,
                                                            "lambda": 7.5}]))
    cb = LagrangeMultiplier(1.0, 0.05, 1.0, path=tmp_path / "lagrangian.json")
    assert cb.lam == 7.5


def test_config_and_cli_select_the_constraint() -> None:
    from agents.cli import build_config, parser
    from agents.config import TrainConfig
    from agents.envs import EnvFactory

    assert TrainConfig().constraint == "penalty"  # the default job keeps the fixed penalty
    c = build_config(parser().parse_args(["--constraint", "lagrangian", "--cost-budget", "0.1"]))
    assert c.constraint == "lagrangian" and c.cost_budget == 0.1
    assert TrainConfig().lagrange_cost_source == "training"
    for bad in ({"constraint": "barrier"}, {"cost_budget": -1.0}, {"lagrange_lr": 0.0},
                {"lagrange_cost_source": "noisy"}, {"lagrange_probe_episodes": 0}):
        with pytest.raises(ValueError):
            TrainConfig(**bad)
    env = EnvFactory(("flat",), cost_penalty=2.0, adaptive=True)()
    assert isinstance(env, AdaptiveCostPenalty) and env.get_lambda() == 2.0
    env.close()


TINY = """\
algo: sac
warmstart: bc+demos
timesteps: 300
checkpoint_every: 300
constraint: lagrangian
cost_budget: 0.0
lagrange_update_episodes: 1
algo_kwargs: {batch_size: 32, buffer_size: 5000, policy_kwargs: {net_arch: [16]}}
demos: {episodes: 2, workers: 1, seed: 0}
bc: {epochs: 2, critic_steps: 10, freeze_steps: 50}
eval: {episodes: 1, terrains: [flat], every: 0, plot_paths: 0}
train_terrains: [flat]
"""


def test_train_py_lagrangian_run_logs_the_multiplier(tmp_path) -> None:
    from agents.config import load
    from agents.train import execute, prepare

    (tmp_path / "c.yaml").write_text(TINY)
    cfg = load(tmp_path / "c.yaml")
    run = tmp_path / "run"
    assert execute(prepare(cfg, run, False), evaluate=False) == 0
    hist = json.loads((run / "lagrangian.json").read_text())
    assert hist and all(h["lambda"] >= 5.0 for h in hist)  # budget 0: it never falls
    assert all("probe_steps" not in h for h in hist)
    header = (run / "logs" / "session0" / "progress.csv").read_text().splitlines()[0]
    assert "lagrangian/lambda" in header and "lagrangian/episode_cost" in header


def test_train_py_lagrangian_run_with_the_deterministic_probe(tmp_path) -> None:
    from agents.config import load
    from agents.train import execute, prepare

    (tmp_path / "c.yaml").write_text(TINY + "lagrange_cost_source: deterministic\n"
                                     "lagrange_probe_episodes: 1\n")
    cfg = load(tmp_path / "c.yaml")
    run = tmp_path / "run"
    assert execute(prepare(cfg, run, False), evaluate=False) == 0
    hist = json.loads((run / "lagrangian.json").read_text())
    assert hist and all(h["probe_steps"] > 0 and "training_episode_cost" in h for h in hist)
    assert np.all(np.diff([h["probe_steps"] for h in hist]) > 0)
