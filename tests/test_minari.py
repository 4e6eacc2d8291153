"""Demonstrations as a Minari dataset: 20 demos round-trip, the env is recovered, and
train.py trains from ``--demos minari:ID``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents import demos as demos_mod
from tests.test_agents import synthetic_demos

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

ID = "excavgym/ur5dig-test-v0"


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path


def _demos(episodes=20, steps=6):
    d = synthetic_demos(n=episodes * steps, episodes=episodes, seed=4)
    rng = np.random.default_rng(5)
    labels = np.clip(d.actions + rng.normal(0, 0.1, d.actions.shape), -1, 1).astype(np.float32)
    terminals = d.terminals.copy()
    terminals[np.flatnonzero(d.dones)[::3]] = False  # some episodes end on the time limit
    return dataclasses.replace(
        d, labels=labels, terminals=terminals, episode_seeds=np.arange(100, 100 + episodes),
        episode_success=rng.uniform(size=episodes) > 0.3,
        episode_kbf=rng.uniform(1, 2, episodes),
        episode_return=np.array([d.rewards[d.episode == e].sum(dtype=np.float64)
                                 for e in range(episodes)]))


def test_twenty_demos_round_trip_and_recover_the_env(store):
    from agents.minari_io import from_minari, to_minari

    d = _demos()
    to_minari(d, ID, kinds=("flat",))
    ds = minari.load_dataset(ID)
    assert ds.total_episodes == 20 and ds.total_steps == len(d)
    ep = next(iter(ds.iterate_episodes()))
    assert ep.observations.shape == (7, 37) and ep.actions.shape == (6, 4)
    back = from_minari(ID)
    for k in ("obs", "next_obs", "actions", "labels", "rewards", "dones", "terminals",
              "episode", "episode_seeds", "episode_success"):
        np.testing.assert_array_equal(getattr(back, k), getattr(d, k), err_msg=k)
    np.testing.assert_allclose(back.episode_kbf, d.episode_kbf)
    np.testing.assert_allclose(back.episode_return, d.episode_return, rtol=1e-6)
    # the same through the demos loader train.py uses
    np.testing.assert_array_equal(demos_mod.load(f"minari:{ID}").labels, d.labels)
    env = ds.recover_environment()
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and info["terrain_kind"] == "flat"
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert np.isfinite(r) and "cost_rule1" in info
    assert env.spec.max_episode_steps == 150
    env.close()
    with pytest.raises(ValueError, match="already exists"):
        to_minari(d, ID)


def test_missing_dataset_is_one_error_naming_it(store):
    with pytest.raises(ValueError, match="Minari dataset 'excavgym/none-v0' cannot be loaded"):
        demos_mod.load("minari:excavgym/none-v0")


def test_train_from_a_minari_dataset(store):
    from agents.cli import build_config, parser
    from agents.minari_io import to_minari
    from agents.train import execute, prepare

    to_minari(_demos(episodes=4, steps=20), ID)
    out = store / "run"
    a = parser().parse_args(["--algo", "sac", "--demos", f"minari:{ID}", "--timesteps", "40",
                             "--out", str(out)])
    cfg = build_config(a)
    cfg = dataclasses.replace(cfg, algo_kwargs={"batch_size": 16, "buffer_size": 500,
                                                "policy_kwargs": {"net_arch": [16]}},
                              bc=dataclasses.replace(cfg.bc, epochs=2, critic_steps=5,
                                                     freeze_steps=0),
                              eval=dataclasses.replace(cfg.eval, every=0),
                              train_terrains=("flat",))
    plan = prepare(cfg, out, False, ["train.py"])
    assert plan.demos_file == __import__("pathlib").Path(f"minari:{ID}")
    assert execute(plan, evaluate=False) == 0
    stored = demos_mod.load(out / "demos.npz")  # the run folder keeps a copy
    assert stored.n_episodes == 4 and len(stored) == 80
    assert (out / "final_model.zip").is_file()
