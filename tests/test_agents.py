"""Agents: the planner expert, demonstrations, behaviour cloning, warm starts, config,
checkpoints and the evaluation table (all fast: ~20 s together)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

gym = pytest.importorskip("gymnasium")

from agents import bc, demos, warmstart  # noqa: E402
from agents.config import TrainConfig, from_mapping, load  # noqa: E402
from agents.demos import DemoSet  # noqa: E402
from agents.envs import make_env  # noqa: E402
from agents.expert import ExpertConfig, PlannerExpert, run_episode  # noqa: E402

torch.set_num_threads(1)


# --------------------------------------------------------------------- helpers
def synthetic_demos(n=600, obs_dim=37, episodes=6, seed=0, low=-1.0, high=1.0) -> DemoSet:
    """A smooth, learnable obs -> action map (actions inside the space's bounds)."""
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-1, 1, (n, obs_dim)).astype(np.float32)
    w = rng.normal(0, 0.5, (obs_dim, 4))
    unit = np.tanh(obs @ w)  # in (-1, 1)
    actions = (low + (unit + 1) * 0.5 * (high - low)).astype(np.float32)
    ep = np.repeat(np.arange(episodes), n // episodes)
    dones = np.zeros(n, bool)
    dones[np.r_[np.nonzero(np.diff(ep))[0], n - 1]] = True
    terminals = dones.copy()
    terminals[-1] = False  # the last episode ends on the time limit
    return DemoSet(
        obs=obs, next_obs=np.roll(obs, -1, 0), actions=actions, labels=actions.copy(),
        rewards=rng.normal(size=n).astype(np.float32), dones=dones, terminals=terminals,
        episode=ep, episode_seeds=np.arange(episodes), episode_success=np.ones(episodes, bool),
        episode_kbf=np.ones(episodes), episode_return=np.zeros(episodes), attempted=episodes,
    )


class BoxEnv(gym.Env):
    """A tiny env with an action space that is not [-1, 1] (so scaling is visible)."""

    def __init__(self, obs_dim=37, low=0.0, high=2.0):
        self.observation_space = gym.spaces.Box(-5, 5, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(low, high, (4,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


# --------------------------------------------------------------------- expert
@pytest.fixture(scope="module")
def dig_env():
    env = make_env(("flat", "slope", "random"))
    yield env
    env.close()


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_expert_succeeds(dig_env, seed):
    expert = PlannerExpert(dig_env)
    out = run_episode(dig_env, expert, seed=seed, record=True)
    info = out["final_info"]
    assert info["is_success"], info["terminated_reason"]
    assert info["target_lo"] <= info["kbf"] <= info["target_hi"]
    assert sum(i["cost"] for i in out["infos"]) < 0.05
    assert expert.plans >= 1 and expert.last_plan.success


def test_expert_plans_with_a_rule5_margin(dig_env):
    from excav_gym.config import RuleConfig

    rules = RuleConfig()
    assert ExpertConfig(push_margin=0.0, exit_heading_margin_deg=0.0).plan_rules(rules) is rules
    cone = ExpertConfig(push_margin=0.0, exit_heading_margin_deg=5.0).plan_rules(rules)
    assert cone.exit_heading_cone == pytest.approx(rules.exit_heading_cone - np.radians(5.0))
    assert dataclasses.replace(cone, exit_heading_cone=rules.exit_heading_cone) == rules
    tight = ExpertConfig(push_margin=0.1).plan_rules(rules)
    assert tight.push_tol == pytest.approx(rules.push_tol - 0.1)
    assert dataclasses.replace(tight, push_tol=rules.push_tol) == rules  # nothing else
    # a plan for the tightened rules keeps the margin on the dense check; a default plan does not
    from excav_gym.terrain import parse_spec
    from planners.one_stage import plan as one_stage_plan
    from planners.problem import check_samples, check_setting, make_setting
    from planners.request import PlanRequest

    def rule5_at(res, req, push_tol):
        setting = check_setting(make_setting(req), req)
        setting = dataclasses.replace(setting, rules=dataclasses.replace(rules, push_tol=push_tol))
        t = np.linspace(0.0, res.duration, 241)
        q, qd, qdd = res.sample(t)
        return check_samples(setting, t, q[:, 1:4], qd[:, 1:4], qdd[:, 1:4]).violations["rule5"]

    base = dict(terrain=parse_spec("flat:0.0"), start_x=0.7, kbf=(2.0, 2.5), seed=0)
    req_tight = PlanRequest(**base, rules=tight)
    req_plain = PlanRequest(**base, rules=rules)
    tight_plan, plain_plan = one_stage_plan(req_tight), one_stage_plan(req_plain)
    assert tight_plan.success and plain_plan.success
    assert rule5_at(tight_plan, req_tight, -0.09) == 0.0
    assert rule5_at(plain_plan, req_plain, -0.09) > 0.0


def _entry_jump(env, cfg: ExpertConfig, seed: int) -> float:
    """Largest step change of the expert's wrist action over the approach -> dig switch."""
    expert = PlannerExpert(env, cfg)
    obs, _ = env.reset(seed=seed)
    acts, phases, first, done = [], [], True, False
    while not done and len(acts) < 60:
        a = expert.act(obs, first)
        first = False
        acts.append(a)
        phases.append(expert.phase)
        obs, _, term, trunc, _ = env.step(a)
        done = term or trunc
    k = phases.index("dig")
    wrist = np.array(acts)[max(k - 3, 0) : k + 4, 3]
    return float(np.max(np.abs(np.diff(wrist))))


def test_smooth_entry_joins_the_plan_without_a_velocity_jump(dig_env):
    # the straight entry line ends at the plan's heading *rate*: no jump for a learner to blur
    smooth = _entry_jump(dig_env, ExpertConfig(), 0)
    plain = _entry_jump(dig_env, ExpertConfig(smooth_entry=False), 0)
    assert smooth < 0.15 < plain, (smooth, plain)


def test_cost_penalty_env_reward():
    from agents.envs import EnvFactory

    plain, pen = EnvFactory(("flat",))(), EnvFactory(("flat",), cost_penalty=2.0)()
    a = np.array([0.0, 0.6, -0.8, 0.9], np.float32)  # drives the bucket into the soil
    plain.reset(seed=5)
    pen.reset(seed=5)
    seen = 0.0
    for _ in range(25):
        _, r0, *_, i0 = plain.step(a)
        _, r1, *_, i1 = pen.step(a)
        assert i1["cost"] == pytest.approx(i0["cost"])
        assert r1 == pytest.approx(r0 - 2.0 * i0["cost"])
        seen += i0["cost"]
    assert seen > 0  # the check above compared a real penalty
    plain.close()
    pen.close()


def test_expert_predict_interface_and_replan(dig_env):
    expert = PlannerExpert(dig_env, ExpertConfig(n_starts=4))
    obs, _ = dig_env.reset(seed=2)
    a, state = expert.predict(obs, episode_start=np.array([True]))
    assert a.shape == (4,) and a.dtype == np.float32 and state is None
    assert np.all(np.abs(a) <= 1.0)
    a2, _ = expert.predict(obs[None])  # batch of one
    assert a2.shape == (1, 4)
    with pytest.raises(ValueError, match="one environment"):
        expert.predict(np.stack([obs, obs]))
    # walk into the soil, then replan from there (DAgger oracle): it resynchronises
    done, steps = False, 0
    while not done and expert.phase != "dig":
        obs, _, term, trunc, info = dig_env.step(expert.act(obs))
        done, steps = term or trunc, steps + 1
    for _ in range(15):
        obs, _, term, trunc, info = dig_env.step(expert.act(obs))
    assert info["in_soil"]
    assert expert.replan(obs) is True
    assert expert.phase == "dig"
    assert np.all(np.abs(expert.act(obs)) <= 1.0)


# --------------------------------------------------------------------- demos
def test_demos_save_load_roundtrip(tmp_path):
    d = synthetic_demos()
    p = demos.save(d, tmp_path / "d.npz")
    assert not list(tmp_path.glob("*.tmp"))
    e = demos.load(p)
    assert len(e) == len(d) and e.n_episodes == d.n_episodes
    np.testing.assert_array_equal(e.actions, d.actions)
    np.testing.assert_array_equal(e.labels, d.labels)
    np.testing.assert_array_equal(e.terminals, d.terminals)
    # a version-1 file (no labels) reads its actions as the labels
    z = dict(np.load(p))
    del z["labels"]
    z["format_version"] = np.array(1)
    np.savez(tmp_path / "v1.npz", **z)
    np.testing.assert_array_equal(demos.load(tmp_path / "v1.npz").labels, d.actions)
    # env steps spent (dropped episodes included) survive the file; older files: the kept ones
    d2 = dataclasses.replace(d, env_steps=len(d) + 250)
    assert demos.load(demos.save(d2, tmp_path / "s.npz")).steps_used == len(d) + 250
    assert demos.load(tmp_path / "v1.npz").steps_used == len(d)
    assert DemoSet.concat([d2, d]).steps_used == 2 * len(d) + 250


def test_noisy_expert_episode_keeps_expert_labels(dig_env):
    out = run_episode(dig_env, PlannerExpert(dig_env), seed=1, noise=0.1)
    acts, labels = np.array(out["actions"]), np.array(out["labels"])
    assert acts.shape == labels.shape and np.all(np.abs(acts) <= 1.0)
    diff = acts - labels
    assert 0.05 < np.std(diff[np.abs(labels) < 0.9]) < 0.15  # the executed actions are noisy
    quiet = run_episode(dig_env, PlannerExpert(dig_env), seed=1)
    np.testing.assert_array_equal(np.array(quiet["actions"]), np.array(quiet["labels"]))
    with pytest.raises(ValueError, match="noise=2.0 is invalid"):
        demos.collect(1, noise=2.0, progress=False)


def test_demos_missing_or_corrupt_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="nothere.npz does not exist"):
        demos.load(tmp_path / "nothere.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip archive at all")
    with pytest.raises(ValueError, match="bad.npz is corrupt"):
        demos.load(bad)
    partial = tmp_path / "partial.npz"
    np.savez(partial, obs=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="partial.npz lacks"):
        demos.load(partial)
    d = synthetic_demos()
    broken = tmp_path / "broken.npz"
    demos.save(d, broken)
    z = dict(np.load(broken))
    z["actions"] = z["actions"][:-5]
    np.savez(broken, **z)
    with pytest.raises(ValueError, match="broken.npz"):
        demos.load(broken)


def test_collect_in_a_process_pool(tmp_path):
    d = demos.collect(2, seed=0, kinds=("flat",), workers=2, progress=False)
    assert d.n_episodes == 2 and d.success_rate == 1.0
    assert d.dones.sum() == 2 and np.all(np.abs(d.actions) <= 1)
    assert d.env_steps >= len(d)  # every episode the pool ran is counted


# --------------------------------------------------------------------- BC
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_bc_loss_falls_and_reproduces_actions(algo):
    from agents.algos import make_model

    d = synthetic_demos(n=800)
    # executed actions are the labels plus noise (DART): cloning must fit the labels
    noisy = np.clip(d.labels + np.random.default_rng(3).normal(0, 0.3, d.labels.shape), -1, 1)
    d = dataclasses.replace(d, actions=noisy.astype(np.float32))
    model = make_model(algo, BoxEnv(low=-1.0, high=1.0), 0, warm=True,
                       overrides={"policy_kwargs": {"net_arch": [64, 64]}})
    res = bc.clone(model, d, epochs=60, batch_size=64, lr=3e-3)
    assert res.losses[-1] < 0.2 * res.losses[0]
    pred = bc.predict_scaled(model, d.obs)
    assert np.mean(np.abs(pred - d.labels)) < 0.08
    assert np.mean(np.abs(pred - d.actions)) > 0.15  # not the noisy executed actions
    act, _ = model.predict(d.obs[:50], deterministic=True)
    assert np.mean(np.abs(act - d.labels[:50])) < 0.1


def test_bc_ppo_log_likelihood_keeps_log_std():
    from agents.algos import make_model

    d = synthetic_demos(n=800)
    model = make_model("ppo", BoxEnv(low=-1.0, high=1.0), 0, warm=True,
                       overrides={"n_steps": 64, "batch_size": 64,
                                  "policy_kwargs": {"net_arch": [64, 64]}})
    res = bc.clone(model, d, epochs=40, batch_size=64, lr=3e-3, ppo_log_std=-1.0)
    assert res.losses[-1] < res.losses[0] - 0.5
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -1.0)
    assert model.policy.log_std.requires_grad  # RL may adapt it afterwards
    assert res.value_losses and res.value_losses[-1] < res.value_losses[0]
    assert np.mean(np.abs(bc.predict_scaled(model, d.obs) - d.actions)) < 0.1


def test_replay_buffer_holds_scaled_demo_actions():
    from agents.algos import make_model

    d = synthetic_demos(n=120, low=0.0, high=2.0)  # env actions in [0, 2]
    model = make_model("sac", BoxEnv(low=0.0, high=2.0), 0, warm=True,
                       overrides={"buffer_size": 1000})
    n = warmstart.load_replay(model, d)
    buf = model.replay_buffer
    assert n == len(d) == buf.size()
    stored = buf.actions[:n, 0]
    np.testing.assert_allclose(stored, d.actions - 1.0, atol=1e-6)  # [0, 2] -> [-1, 1]
    np.testing.assert_allclose(stored, model.policy.scale_action(d.actions), atol=1e-6)
    assert stored.min() >= -1 and stored.max() <= 1
    np.testing.assert_array_equal(buf.dones[:n, 0], d.dones)
    np.testing.assert_array_equal(buf.timeouts[:n, 0], d.dones & ~d.terminals)
    np.testing.assert_allclose(buf.observations[:n, 0], d.obs)


def test_warmstart_registry_and_compatibility():
    assert set(warmstart.WARM_STARTS) >= {"bc", "demos", "residual", "none", "bc+demos"}
    with pytest.raises(ValueError, match="unknown warm-start mode 'magic'"):
        warmstart.get("magic", "sac")
    with pytest.raises(ValueError, match="off-policy"):
        warmstart.get("demos", "ppo")
    assert warmstart.get("bc", "ppo").needs_demos


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_residual_mode_starts_with_a_zero_correction(algo):
    from agents.algos import make_model

    env = BoxEnv(low=-1.0, high=1.0)
    extra = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"buffer_size": 100}
    model = make_model(algo, env, 0, warm=True, overrides={**extra, "policy_kwargs": {"net_arch": [16]}})
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 37)).astype(np.float32)
    assert np.max(np.abs(model.predict(obs, deterministic=True)[0])) > 1e-4  # random init
    cfg = TrainConfig(algo=algo, warmstart="residual")
    info = warmstart.get("residual", algo).apply(model, None, cfg)
    assert info["zeroed"]
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], 0.0, atol=1e-7)
    if algo == "sac":  # it still explores, gently
        _, log_std, _ = model.actor.get_action_dist_params(torch.as_tensor(obs))
        np.testing.assert_allclose(log_std.detach().numpy(), -2.0)


def test_residual_wrapper_zero_correction_is_the_expert():
    from agents.residual import ResidualExpert

    env = ResidualExpert(make_env(("flat",)), scale=0.3)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (env.unwrapped.observation_space.shape[0] + 4,)
    assert env.observation_space.contains(obs)
    a_e = obs[-4:].copy()
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    np.testing.assert_allclose(info["expert_action"], a_e)
    np.testing.assert_allclose(info["residual"], 0.0, atol=1e-7)
    with pytest.raises(ValueError, match="residual scale"):
        ResidualExpert(make_env(("flat",)), scale=0.0)
    env.close()


# --------------------------------------------------------------------- config
def test_config_yaml_unknown_keys_and_values(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("algo: td3\nbc:\n  epochs: 3\neval:\n  terrains: [flat]\n")
    c = load(p)
    assert c.algo == "td3" and c.bc.epochs == 3 and c.eval.terrains == ("flat",)
    assert c.held_out == ()
    for text, match in [
        ("bogus: 1\n", "unknown key 'bogus'"),
        ("bc:\n  epochz: 3\n", "unknown key 'bc.epochz'"),
        ("timesteps: 0\n", "timesteps=0"),
        ("algo: dqn\n", "unknown algorithm 'dqn'"),
        ("algo_kwargs: {gamma_typo: 0.9}\n", "algo_kwargs.gamma_typo"),
        ("expert: {kpp: 1}\n", "expert.kpp"),
        ("train_terrains: [moon]\n", "train_terrains"),
        ("cost_penalty: -1\n", "cost_penalty=-1.0 is invalid"),
        ("expert: {push_margin: 0.7}\n", "push_margin=0.7 is invalid"),
        ("expert: {exit_heading_margin_deg: 40}\n", "exit_heading_margin_deg=40.0 is invalid"),
        ("demos: {noise: -0.1}\n", "demos.noise=-0.1 is invalid"),
    ]:
        p.write_text(text)
        with pytest.raises(ValueError, match=match):
            load(p)
    with pytest.raises(ValueError, match="does not exist"):
        load(tmp_path / "none.yaml")
    p.write_text("a: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load(p)
    c = TrainConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.algo = "td3"  # frozen
    assert from_mapping(TrainConfig, {"seed": 3}).seed == 3
    from pathlib import Path

    shipped = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"
    assert load(shipped) == TrainConfig()  # the shipped file documents the defaults


# --------------------------------------------------------------------- checkpoints
def test_checkpoints_atomic_and_validated(tmp_path):
    from agents import checkpoints
    from agents.algos import make_model

    model = make_model("td3", BoxEnv(low=-1.0, high=1.0), 0, warm=True,
                       overrides={"buffer_size": 100, "policy_kwargs": {"net_arch": [8]}})
    e = checkpoints.save_checkpoint(model, tmp_path, 10)
    checkpoints.save_checkpoint(model, tmp_path, 20)
    checkpoints.save_checkpoint(model, tmp_path, 30)
    got = checkpoints.latest(tmp_path)
    assert got["steps"] == 30 and got["model"].is_file() and got["replay"].is_file()
    assert len(list((tmp_path / "checkpoints").glob("step_*.zip"))) == checkpoints.KEEP
    assert not list((tmp_path / "checkpoints").glob("*.tmp"))
    assert e["model"] == "step_000000010.zip"
    got["model"].write_bytes(b"garbage")
    with pytest.raises(ValueError, match="is corrupt"):
        checkpoints.latest(tmp_path)
    (tmp_path / "checkpoints" / "latest.json").write_text("{not json")
    with pytest.raises(ValueError, match="manifest .* is corrupt"):
        checkpoints.latest(tmp_path)
    with pytest.raises(ValueError, match="no checkpoint"):
        checkpoints.latest(tmp_path / "elsewhere")


# --------------------------------------------------------------------- evaluation
@pytest.mark.parametrize("backend", ["numpy", "torch"])
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_policy_agent_acts_like_sb3_predict(algo, backend):
    from agents.algos import make_model
    from agents.policy_agent import PolicyAgent

    env = BoxEnv(low=0.0, high=2.0)
    extra = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"buffer_size": 100}
    model = make_model(algo, env, 0, warm=True,
                       overrides={**extra, "policy_kwargs": {"net_arch": [16]}})
    agent = PolicyAgent(model, env, backend=backend)
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 37)).astype(np.float32)
    for o in obs:
        ref, _ = model.predict(o, deterministic=True)
        np.testing.assert_allclose(agent.act(o), ref, atol=1e-5)


def test_policy_agent_rejects_an_unknown_backend():
    from agents.algos import make_model
    from agents.policy_agent import PolicyAgent

    env = BoxEnv()
    model = make_model("td3", env, 0, warm=True, overrides={"buffer_size": 100})
    with pytest.raises(ValueError, match="unknown inference backend 'onnx'; allowed: numpy"):
        PolicyAgent(model, env, backend="onnx")


def test_evaluation_table_has_every_column(tmp_path):
    from agents import eval_tables as tab
    from agents import evaluate as ev

    class Still:
        def act(self, obs, new_episode=False):
            return np.zeros(4, np.float32)

    agents = {"still": (lambda env: Still(), lambda kind: make_env((kind,)))}
    res = ev.evaluate_agents(agents, ("flat", "random"), 1, 7, ("flat",), record=1,
                             progress=False)
    keys = [k for k, _ in tab.COLUMNS]
    for row in res["rows"]:
        assert set(keys) <= set(row)
    assert [r["terrain"] for r in res["rows"]] == ["flat", "random", "all"]
    assert [r["held_out"] for r in res["rows"]] == [False, True, False]
    assert res["rows"][0]["success_rate"] == 0.0 and res["rows"][0]["latency_ms"] > 0
    md = tab.markdown(res["rows"])
    header = md.splitlines()[0]
    for _, h in tab.COLUMNS:
        assert f" {h} " in header
    data = tab.write_results(tmp_path, res, {"title": "t"})
    assert (tmp_path / "results.json").is_file() and (tmp_path / "results.md").is_file()
    assert data["columns"] == keys
    from agents import plots

    paths = plots.bucket_paths(res["records"], tmp_path)
    assert paths and all(p.is_file() for p in paths)


# --------------------------------------------------------------------- actor guard
def test_reg_norms_scale_the_q_term():
    from agents.callbacks import REG_NORMS, ActorGuard

    class Critic:  # Q(s, a) = 3 * sum(a) + 10: |Q| ~ 10, ||dQ/da|| = 3 * sqrt(4) = 6
        def q1_forward(self, obs, act):
            return 3.0 * act.sum(dim=1, keepdim=True) + 10.0

    obs = torch.zeros(8, 5)
    act = torch.zeros(8, 4, requires_grad=False)
    assert REG_NORMS["q"](Critic(), obs, act) == pytest.approx(10.0)
    assert REG_NORMS["dq_da"](Critic(), obs, act) == pytest.approx(6.0)
    with pytest.raises(ValueError, match="norm='abs' is invalid; allowed: q, dq_da"):
        ActorGuard(norm="abs")
    with pytest.raises(ValueError, match="bc.reg_norm='abs' is invalid"):
        from_mapping(TrainConfig, {"bc": {"reg_norm": "abs"}})


def test_anchor_holds_the_actor_near_its_start():
    from agents.algos import make_model
    from agents.callbacks import ActorGuard

    def drift(anchor: float) -> float:
        env = BoxEnv(low=-1.0, high=1.0)
        model = make_model("td3", env, 0, warm=True, overrides={
            "policy_kwargs": {"net_arch": [32, 32]}, "learning_starts": 0, "batch_size": 32,
            "learning_rate": 3e-3})
        obs = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (64, 37)), dtype=torch.float32)
        with torch.no_grad():
            before = model.actor(obs).clone()
        model.learn(300, callback=ActorGuard(anchor=anchor, batch_size=32))
        with torch.no_grad():
            return float(torch.mean((model.actor(obs) - before) ** 2))

    free, held = drift(0.0), drift(1000.0)
    assert held < 0.2 * free, (held, free)
    with pytest.raises(ValueError, match="bc.anchor=-1.0 is invalid"):
        from_mapping(TrainConfig, {"bc": {"anchor": -1}})


def test_pretrain_critic_leaves_no_logger_folder_behind(tmp_path, monkeypatch) -> None:
    """A model that never learned gets an output-less logger, not SB3's temp-folder one."""
    import gymnasium as gym
    from stable_baselines3 import TD3

    from agents.warmstart import pretrain_critic

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))  # where configure(None) would write
    env = gym.make("Pendulum-v1")
    model = TD3("MlpPolicy", env, learning_starts=0, verbose=0, seed=0)
    obs, _ = env.reset(seed=0)
    for _ in range(64):
        a = env.action_space.sample()
        nxt, r, term, trunc, _ = env.step(a)
        model.replay_buffer.add(obs, nxt, a, r, term, [{}])
        obs = nxt
    pretrain_critic(model, 3, 16)
    assert not (tmp_path / "sb3").exists()
