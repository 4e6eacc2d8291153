"""NumpyPolicy: the numpy copy of an SB3 policy acts exactly like ``model.predict``."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

gym = pytest.importorskip("gymnasium")

from agents.algos import make_model  # noqa: E402
from agents.inference import NumpyPolicy  # noqa: E402

torch.set_num_threads(1)


class BoxEnv(gym.Env):
    def __init__(self, obs_dim=9, low=-0.5, high=2.0):
        self.observation_space = gym.spaces.Box(-5, 5, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(low, high, (3,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def _model(algo, arch, activation=None):
    extra = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"buffer_size": 100}
    kw = {"net_arch": arch}
    if activation is not None:
        kw["activation_fn"] = activation
    return make_model(algo, BoxEnv(), 0, warm=True, overrides={**extra, "policy_kwargs": kw})


def _perturb(model, seed=0):
    """Random weights far from the initialisation (so the tanh squash is exercised)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.8)


@pytest.mark.parametrize("activation", [None, nn.Tanh, nn.ELU, nn.LeakyReLU])
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_numpy_policy_matches_predict(algo, activation):
    model = _model(algo, [32, 16], activation)
    _perturb(model)
    pol = NumpyPolicy.from_model(model)
    obs = np.random.default_rng(1).uniform(-3, 3, (40, 9)).astype(np.float32)
    ref = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    got = np.stack([pol(o) for o in obs])
    np.testing.assert_allclose(got, ref, atol=2e-5)
    np.testing.assert_allclose(pol(obs), ref, atol=2e-5)  # batched
    assert np.all(got >= -0.5 - 1e-9) and np.all(got <= 2.0 + 1e-9)
    # a different network gives different actions (the copy is not a constant)
    _perturb(model, seed=5)
    assert np.max(np.abs(NumpyPolicy.from_model(model)(obs) - got)) > 1e-3


def test_numpy_policy_is_a_snapshot():
    model = _model("td3", [8])
    pol = NumpyPolicy.from_model(model)
    o = np.ones(9, np.float32)
    before = pol(o)
    _perturb(model)
    np.testing.assert_array_equal(pol(o), before)


def test_numpy_policy_bad_input():
    pol = NumpyPolicy.from_model(_model("td3", [8]))
    with pytest.raises(ValueError, match=r"observation of shape \(5,\) does not match .* 9"):
        pol(np.zeros(5))
    with pytest.raises(ValueError, match="supports SB3 SAC, TD3 and PPO models, not str"):
        NumpyPolicy.from_model("model")


def test_numpy_policy_rejects_unknown_layers():
    model = _model("td3", [8])
    model.actor.mu = nn.Sequential(nn.Linear(9, 8), nn.Dropout(0.1), nn.Linear(8, 3), nn.Tanh())
    with pytest.raises(ValueError, match="cannot evaluate a Dropout module"):
        NumpyPolicy.from_model(model)


def test_algo_registry_is_the_one_detector():
    import importlib.util

    from stable_baselines3 import SAC

    from agents.algos import ALGOS, CONTRIB, FAMILY, algo_class, algo_kind, algo_name, registry

    have = [a for a in ALGOS if a not in CONTRIB or importlib.util.find_spec("sb3_contrib")]
    assert sorted(registry().values()) == sorted(have)  # sb3-contrib's when installed
    for name in have:
        m = object.__new__(algo_class(name))
        assert algo_name(m) == name and algo_kind(m) == FAMILY[name]
    assert {FAMILY[n] for n in ("tqc", "crossq")} == {"sac"}  # SAC's actor
    sub = type("MyTunedSAC", (SAC,), {})  # subclasses keep their kind, whatever the name
    assert algo_kind(object.__new__(sub)) == "sac"
    saccade = type("Saccade", (), {})  # a name starting "sac" is not an algorithm
    with pytest.raises(ValueError, match="SAC, TD3 and PPO models, not Saccade"):
        algo_kind(saccade())
