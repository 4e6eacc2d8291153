"""sb3-contrib's TQC and CrossQ: registered, warm-started like SAC (BC on the actor,
demos in the replay buffer, critic warm-up, the actor guard), deployed by NumpyPolicy,
and a one-line error naming the package when it is missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import bc, warmstart
from agents.algos import algo_kind, algo_name, make_model
from agents.config import BCConfig, TrainConfig
from agents.inference import NumpyPolicy
from tests.test_agents import BoxEnv, synthetic_demos

pytest.importorskip("sb3_contrib")
ROOT = Path(__file__).resolve().parents[1]
torch.set_num_threads(1)

SMALL = {
    "tqc": {"policy_kwargs": {"net_arch": [64, 64], "n_quantiles": 5}, "batch_size": 32,
            "buffer_size": 2000, "top_quantiles_to_drop_per_net": 1},
    "crossq": {"policy_kwargs": {"net_arch": {"pi": [64, 64], "qf": [64, 64]}},
               "batch_size": 32, "buffer_size": 2000},
}


def _model(algo, low=-1.0, high=1.0):
    return make_model(algo, BoxEnv(low=low, high=high), 0, warm=True, overrides=SMALL[algo])


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_registry_names_and_family(algo):
    model = _model(algo)
    assert algo_name(model) == algo and algo_kind(model) == "sac"
    assert model.learning_starts == 0  # warm: no uniform-random warm-up
    assert warmstart.get("bc+demos", algo).needs_demos


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_bc_on_the_actor_and_numpy_copy_match_predict(algo):
    model = _model(algo, low=0.0, high=2.0)
    d = synthetic_demos(n=800, low=0.0, high=2.0)
    before = np.mean(np.abs(model.predict(d.obs[:100], deterministic=True)[0] - d.labels[:100]))
    res = bc.clone(model, d, epochs=60, batch_size=64, lr=3e-3)
    assert res.losses[-1] < 0.2 * res.losses[0]
    act, _ = model.predict(d.obs[:100], deterministic=True)
    after = np.mean(np.abs(act - d.labels[:100]))
    assert after < 0.15 < before, (before, after)
    if algo == "crossq":  # the running statistics moved: the copy folds non-trivial norms
        bn = [m for m in model.actor.modules() if hasattr(m, "ra_mean")]
        assert bn and float(bn[0].ra_var.mean()) != pytest.approx(1.0, abs=1e-3)
    pol = NumpyPolicy.from_model(model)
    obs = np.random.default_rng(2).uniform(-1, 1, (30, 37)).astype(np.float32)
    ref = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    np.testing.assert_allclose(pol(obs), ref, atol=3e-5)
    from agents.policy_agent import PolicyAgent

    agent = PolicyAgent(model, BoxEnv(low=0.0, high=2.0), backend="torch")
    np.testing.assert_allclose(np.stack([agent.act(o) for o in obs]), ref, atol=3e-5)


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_bc_demos_warm_start_and_guarded_learning(algo):
    from agents.callbacks import ActorGuard

    d = synthetic_demos(n=300)
    model = _model(algo)
    cfg = TrainConfig(algo=algo, bc=BCConfig(epochs=5, critic_steps=20, batch_size=32))
    info = warmstart.get("bc+demos", algo).apply(model, d, cfg)
    assert info["replay_demos"] == 300 and model.replay_buffer.size() == 300
    assert info["critic_steps"] == 20
    from agents.callbacks import REG_NORMS

    obs = torch.as_tensor(d.obs[:32])
    act = torch.zeros(32, 4)
    assert REG_NORMS["q"](model.critic, obs, act) >= 1.0
    assert 0.0 < REG_NORMS["dq_da"](model.critic, obs, act) < float("inf")
    guard = ActorGuard(d, alpha=2.5, freeze=20, lr_scale=0.5, batch_size=32, anchor=10.0)
    model.learn(60, callback=guard)
    assert model.num_timesteps == 60


def test_missing_sb3_contrib_is_one_line_naming_the_package(tmp_path):
    code = ("import sys; sys.modules['sb3_contrib'] = None\n"
            "from agents.cli import main\n"
            f"raise SystemExit(main(['--algo', 'tqc', '--out', {str(tmp_path / 'r')!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]  # PyBullet is silent too
    assert len(lines) == 1 and "sb3-contrib" in lines[0], r.stderr
    assert not (tmp_path / "r").exists()
