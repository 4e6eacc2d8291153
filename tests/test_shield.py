"""The rule shield (excav_gym.shield): the QP, the fast margins against rules.py, the
wrapper, that it holds rules 4/5/8 for a policy that breaks them, and its decision time."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from agents.envs import make_env
from agents.expert import PlannerExpert
from agents.rollout import rollout
from excav_gym.shield import (
    DEFAULT_RULES,
    SHIELD_RULES,
    RuleShield,
    Shield,
    ShieldedAgent,
    project_box_halfspaces,
)


def test_projection_feasible_point_unchanged_and_one_halfspace() -> None:
    g, b = np.array([[1.0, 1.0, 0.0, 0.0]]), np.array([0.5])
    a, ok = project_box_halfspaces(np.array([0.1, 0.1, 0.3, -0.2]), g, b)
    assert ok and np.allclose(a, [0.1, 0.1, 0.3, -0.2])
    a, ok = project_box_halfspaces(np.array([0.5, 0.5, 0.0, 0.0]), g, b)
    assert ok and np.allclose(a, [0.25, 0.25, 0.0, 0.0])
    _, ok = project_box_halfspaces(np.zeros(4), np.array([[1.0, 0, 0, 0]]), np.array([-2.0]))
    assert not ok  # a < -2 is outside the box


@pytest.mark.parametrize("seed", range(12))
def test_projection_matches_a_general_qp_solver(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 4))
    g = rng.normal(size=(k, 4))
    a0 = rng.uniform(-1.3, 1.3, size=4)
    inner = rng.uniform(-0.5, 0.5, size=4)  # a feasible point: b >= G inner
    b = g @ inner + rng.uniform(0.0, 0.3, size=k)
    a, ok = project_box_halfspaces(a0, g, b)
    ref = minimize(lambda x: np.sum((x - a0) ** 2), inner, jac=lambda x: 2 * (x - a0),
                   bounds=[(-1, 1)] * 4, method="SLSQP", options={"ftol": 1e-12},
                   constraints=[{"type": "ineq", "fun": lambda x: b - g @ x,
                                 "jac": lambda x: -g}])
    assert ok and np.all(g @ a <= b + 1e-7) and np.all(np.abs(a) <= 1.0)
    assert np.sum((a - a0) ** 2) <= ref.fun + 1e-6


def _states(kind="flat", seed=100_000, n=60):
    env = make_env((kind,))
    ex = PlannerExpert(env)
    seen = []
    rollout(env, lambda o, first: seen.append(o) or ex.act(o, first), seed=seed)
    return env, seen[:n]


@pytest.mark.parametrize("kind", ["flat", "steep"])
def test_fast_margins_equal_the_rules_jacobians(kind: str) -> None:
    env, states = _states(kind)
    sh = Shield(env.unwrapped, rules=SHIELD_RULES)
    rng = np.random.default_rng(0)
    checked = rule5 = exits = 0
    for obs in states:
        for j in range(3):
            a = rng.uniform(-1, 1, size=4)
            x = sh.predict(obs, a)
            if x["t0"] is None:
                x = {**x, "t0": (0.3, -0.1)}
            # rule 5 where the next tip is in; every third draw as an exit (rules 3, 7)
            names = sh._active({**x, "in0": True, "in1": x["in1"] and j != 2})
            exits += "rule3" in names
            fast, ref = sh.margins_and_grads(x, names), sh.reference_margins(x, names)
            for (g, gt, gh), (rg, rgt, rgh) in zip(fast, ref, strict=True):
                assert g == pytest.approx(rg, abs=1e-12)
                np.testing.assert_allclose(gt, rgt, atol=1e-9)
                np.testing.assert_allclose(gh, rgh, atol=1e-12)
                checked += 1
            rule5 += "rule5" in names
    env.close()
    assert checked > 100 and rule5 > 15 and exits > 10


def test_stay_row_is_the_tip_depth_linearised() -> None:
    """The ``stay`` row's gradient is d(z1 - H(r1))/da: checked by finite differences on the
    in-plane joints (the swing's column is zero in every row, as in the tip Jacobian)."""
    env, states = _states("steep")
    sh = Shield(env.unwrapped)
    rng = np.random.default_rng(1)
    for obs in states[::6]:
        a = rng.uniform(-0.8, 0.8, size=4)
        x = sh.predict(obs, a)
        jt = sh._tip_jacobian(x["q1"]) * sh.vmax
        grad = (jt[1] - x["slope1"] * jt[0]) * sh.dt
        assert grad[0] == 0.0
        for i in (1, 2, 3):
            da = np.zeros(4)
            da[i] = 1e-4
            y = sh.predict(obs, a + da)
            fd = ((y["p1"][1] - y["zs1"]) - (x["p1"][1] - x["zs1"])) / 1e-4
            assert fd == pytest.approx(grad[i], abs=2e-4, rel=2e-2)
    env.close()


def _conflicting_rows(obs, a, drop=(), slack=None):
    """A fake ``Shield.rows``: rule 4 ``a0 <= -0.5`` (loosened by its ``slack``) against
    rule 5 ``a0 >= 0.5``; no action keeps both."""
    names = ("rule4", "rule5")
    keep = [i for i, n in enumerate(names) if n not in drop]
    g = np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]])
    b = np.array([-0.5 + (slack or {}).get("rule4", 0.0), -0.5])
    return g[keep], b[keep], tuple(names[i] for i in keep), None


def test_rows_are_dropped_in_order_when_no_action_keeps_them_all(monkeypatch) -> None:
    env = make_env(("flat",))
    obs, _ = env.reset(seed=0)
    sh = Shield(env.unwrapped)
    monkeypatch.setattr(sh, "rows", _conflicting_rows)
    a = sh.project(obs, np.zeros(4, np.float32))
    assert a[0] == pytest.approx(0.5)  # rule 5's row kept, rule 4's given up
    assert sh.last["shield_rows"] == ("rule5",) and not sh.last["shield_feasible"]
    assert sh.stats["infeasible"] == 1
    env.close()


def test_drop_order_decides_which_row_is_given_up(monkeypatch) -> None:
    env = make_env(("flat",))
    obs, _ = env.reset(seed=0)
    sh = Shield(env.unwrapped, drop_order=("rule5", "rule4"))
    monkeypatch.setattr(sh, "rows", _conflicting_rows)
    a = sh.project(obs, np.zeros(4, np.float32))
    assert a[0] == pytest.approx(-0.5) and sh.last["shield_rows"] == ("rule4",)
    with pytest.raises(ValueError, match="drop_order.*rule9"):
        Shield(env.unwrapped, drop_order=("rule9",))
    env.close()


def test_relax_loosens_the_first_dropped_row_by_its_least_slack(monkeypatch) -> None:
    env = make_env(("flat",))
    obs, _ = env.reset(seed=0)
    policy = np.array([1.0, 0.0, 0.0, 0.0], np.float32)  # keeps rule 5, breaks rule 4 by 1.5
    plain, relaxed = Shield(env.unwrapped), Shield(env.unwrapped, relax=True)
    for sh in (plain, relaxed):
        monkeypatch.setattr(sh, "rows", _conflicting_rows)
    assert plain.project(obs, policy)[0] == pytest.approx(1.0)  # rule 4 given up whole
    a = relaxed.project(obs, policy)  # rule 4 broken only as far as rule 5 forces: a0 = 0.5
    assert a[0] == pytest.approx(0.5, abs=2.0 / 2**8) and a[0] >= 0.5 - 1e-9
    assert relaxed.last["shield_rows"] == ("rule4", "rule5")
    assert not relaxed.last["shield_feasible"]
    env.close()


def test_unknown_shield_rule_is_a_one_line_error() -> None:
    env = make_env(("flat",))
    with pytest.raises(ValueError, match="rule1.*allowed: rule3"):
        Shield(env.unwrapped, rules=("rule1",))
    env.close()


class WobblyExpert:
    """The planner with the wrist rocked back and forth (rule 8 and 4 breaks in the soil)."""

    def __init__(self, env):
        self.ex, self.k = PlannerExpert(env), 0

    def act(self, obs, first):
        a = np.array(self.ex.act(obs, first), dtype=float)
        self.k = 0 if first else self.k + 1
        a[3] += 0.2 if self.k % 2 else -0.2
        return np.clip(a, -1, 1)


def _rule_cost(agent, env, seed) -> tuple[float, bool]:
    ep = rollout(env, agent.act, seed=seed, keep_infos=True)
    return sum(ep.info_sum(f"cost_rule{k}") for k in (4, 5, 8)), ep.final_info["is_success"]


def test_shield_lowers_the_rule_cost_of_a_rule_breaking_policy() -> None:
    env = make_env(("flat",))
    plain, ok0 = _rule_cost(WobblyExpert(env), env, 100_000)
    sa = ShieldedAgent(WobblyExpert(env), env)
    shielded, ok1 = _rule_cost(sa, env, 100_000)
    env.close()
    assert plain > 0.5 and shielded < 0.05 * plain, (plain, shielded)
    assert ok0 and ok1  # the dig still succeeds through the shield
    st = sa.shield.stats
    assert st["changed"] > 5 and st["decisions"] > 20
    mean_ms = 1e3 * st["time_s"] / st["decisions"]
    assert mean_ms < 2.0, mean_ms  # target <= 1 ms with the policy; loose for shared CPUs


def test_rule_shield_wrapper_infos_and_time() -> None:
    env = RuleShield(make_env(("mound",)))
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.3, 0.3, 0.3], np.float32))
        assert {"shield_delta", "shield_feasible", "shield_rows"} <= set(info)
    assert env.shield_time_s > 0 and env.shield.stats["decisions"] == 5
    env.close()


def test_fill_row_holds_the_tip_in_only_while_short_of_the_band() -> None:
    env = make_env(("flat",))
    env.reset(seed=0)
    sh = Shield(env.unwrapped)
    x = {"in0": True, "in1": False, "fast1": False, "t1": (0.0, 0.0), "t0": None,
         "kbf": 1.40, "lo": 1.50}
    assert "fill" in sh._active(x)  # leaving at K_bf 1.40 of a band from 1.50: held in
    assert "fill" not in sh._active({**x, "kbf": 1.55})  # in the band: free to leave
    assert "fill" not in sh._active({**x, "in1": True})  # not a step out of the soil
    assert "fill" in DEFAULT_RULES
    assert "fill" not in Shield(env.unwrapped, rules=("rule4", "rule5"))._active(x)
    env.close()


def test_accumulated_rows_end_a_cycle_between_two_active_sets(monkeypatch) -> None:
    env = make_env(("flat",))
    obs, _ = env.reset(seed=0)

    def rows(obs, a, drop=(), slack=None):  # which row is active depends on the action
        if a[0] < 0.25:
            return np.array([[-1.0, 0, 0, 0]]), np.array([-0.5]), ("rule5",), None  # a0 >= .5
        return np.array([[0, -1.0, 0, 0]]), np.array([-0.5]), ("rule5",), None  # a1 >= .5

    cycling, acc = Shield(env.unwrapped), Shield(env.unwrapped, accumulate=True)
    for sh in (cycling, acc):
        monkeypatch.setattr(sh, "rows", rows)
    zero = np.zeros(4, np.float32)
    assert cycling._sequential(obs, zero, ())[0] is None  # A, B, A, B: never settles
    a = acc.project(obs, zero)
    np.testing.assert_allclose(a[:2], [0.5, 0.5], atol=1e-6)  # both rows held at once
    assert acc.last["shield_feasible"]
    env.close()


class Dipper:
    """The planner expert, except that after its tip first leaves the soil the tip is
    pushed straight down for ``steps`` steps (a second entry, as a clone that exits at the
    end of the dig and dips back in)."""

    def __init__(self, env, steps: int = 4):
        self.env, self.ex, self.steps = env, PlannerExpert(env), steps

    def act(self, obs, first):
        from agents.reference import lift_action

        u = self.env.unwrapped
        if first:
            self.was_in, self.left = False, 0
        a = self.ex.act(obs, first)
        if u.decode_observation(obs).in_soil:
            self.was_in = True
        elif self.was_in and self.left < self.steps:
            self.left += 1
            return lift_action(u.arm, u.joint_positions(), u.robot.vmax, (0.0, -1.0), 0.0, 0.3)
        return a


def _entries(env, agent, seed: int) -> tuple[int, float, bool]:
    """(surface entries seen in the observations, rules 2+5+6 cost, success)."""
    n, prev = 0, False

    def act(obs, first):
        nonlocal n, prev
        inside = env.unwrapped.decode_observation(obs).in_soil
        prev = False if first else prev
        n += inside and not prev
        prev = inside
        return agent.act(obs, first)

    ep = rollout(env, act, seed=seed, keep_infos=True)
    return n, sum(ep.info_sum(f"cost_rule{k}") for k in (2, 5, 6)), ep.final_info["is_success"]


def test_out_row_keeps_a_tip_that_left_the_soil_from_a_second_entry() -> None:
    env = make_env(("flat",))
    n0, c0, _ = _entries(env, Dipper(env), 100_000)
    assert "out" in DEFAULT_RULES
    sa = ShieldedAgent(Dipper(env), env)
    n1, c1, ok = _entries(env, sa, 100_000)
    env.close()
    assert n0 >= 2 and c0 > 0.5, (n0, c0)  # unshielded: dips back in, charged rules 5/6
    assert n1 == 1 and c1 < 0.01 and ok, (n1, c1, ok)  # one entry, the dig still succeeds


def test_out_row_is_active_only_after_the_dig_began() -> None:
    env = make_env(("flat",))
    env.reset(seed=0)
    sh = Shield(env.unwrapped, rules=(*DEFAULT_RULES, "out"))
    x = {"in0": False, "in1": True, "fast1": False, "t1": (0.0, -0.01), "t0": None,
         "p1": (0.6, -0.0006), "zs1": 0.0, "kbf": 1.0, "lo": 1.5, "h0": (1.0, 0.0),
         "h1": (1.0, 0.0)}
    assert "out" not in sh._active(x)  # the first entry: free
    sh.dug = True
    assert "out" not in sh._active(x)  # left short of the band: may go back in
    x["kbf"] = 1.6
    assert "out" in sh._active(x)  # the dig is done: no second entry
    sh.out_in_band = False
    assert "out" in sh._active({**x, "kbf": 1.0})
    near = {**x, "in1": False, "p1": (0.6, -0.0001 + 0.0003)}  # 0.2 mm above: inside margin
    assert sh._active(near) == ("out",)
    assert sh._active({**near, "p1": (0.6, 0.002)}) == ()  # well clear
    (g, _, _), = sh.margins_and_grads(x, ("out",))
    assert g == pytest.approx(0.0006 - sh.eps)
    sh.reset()
    assert not sh.dug
    env.close()


def test_out_row_holds_its_margin_to_10_micrometres() -> None:
    """A step that would take the tip 0.1-1 mm back in is projected to the row's margin
    (the depth rows are scaled to cm so that the stopping tolerance is 10 um, not 1 mm)."""
    from agents.reference import lift_action

    env = make_env(("flat",))
    ex, seen = PlannerExpert(env), []
    rollout(env, lambda o, first: seen.append(o) or ex.act(o, first), seed=100_000)
    u = env.unwrapped
    flags = [u.decode_observation(o).in_soil for o in seen]
    k = next(i for i in range(1, len(flags)) if flags[i - 1] and not flags[i])
    sh = Shield(u)
    sh.dug = True
    obs = seen[k]
    q = u.decode_observation(obs).q
    checked = 0
    for frac in (0.01, 0.02, 0.05, 0.1):
        a = lift_action(u.arm, q, u.robot.vmax, (0.0, -1.0), 0.0, frac).astype(float)
        x = sh.predict(obs, a)
        if x["kbf"] < x["lo"] or x["zs1"] - x["p1"][1] <= sh.eps:
            continue  # not a re-entry of a finished dig
        out, ok, names, _ = sh._solve(obs, a)
        y = sh.predict(obs, out)
        assert ok and names in ((), ("out",))
        assert y["zs1"] - y["p1"][1] <= sh.eps - sh.margins["out"] + 1e-5
        checked += 1
    env.close()
    assert checked >= 2


def test_horizon_is_validated_and_one_step_is_the_default() -> None:
    env = make_env(("flat",))
    env.reset(seed=0)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="horizon"):
            Shield(env.unwrapped, horizon=bad)
    with pytest.raises(ValueError, match="ahead_rows"):
        Shield(env.unwrapped, ahead_rows=("rule5",))
    assert Shield(env.unwrapped).horizon == 1
    env.close()


def test_a_horizon_holds_the_tip_in_before_the_exit_step() -> None:
    """With a horizon, ``fill`` (and ``stay``) are active as soon as the command held would
    take the tip out within it, while the next sample is still in the soil."""
    env = make_env(("flat",))
    env.reset(seed=0)
    x = {"in0": True, "in1": True, "inw": False, "fast1": True, "t1": (0.1, 0.0),
         "t0": (0.1, 0.0), "kbf": 1.40, "lo": 1.50}
    one, ahead = Shield(env.unwrapped), Shield(env.unwrapped, horizon=3)
    assert "fill" in ahead._active(x) and "stay" in ahead._active(x)
    assert "fill" not in Shield(env.unwrapped, horizon=3, ahead_rows=("stay",))._active(x)
    assert "fill" not in one._active({**x, "inw": True})  # one step: inw is in1
    env.close()


def test_horizon_depth_row_is_the_shallowest_sample_linearised() -> None:
    """The horizon's depth row: its margin is the shallowest of the held command's samples
    and its gradient ``j dt (J_z - slope J_r) vmax`` matches finite differences of that
    sample's depth (steep terrain, the expert's states)."""
    from excav_gym.shield import _depth_margin

    env, states = _states("steep")
    sh = Shield(env.unwrapped, horizon=4)
    rng = np.random.default_rng(2)
    deeper = 0
    for obs in states[::6]:
        a = rng.uniform(-0.8, 0.8, size=4)
        x = sh.predict(obs, a)
        one = _depth_margin(x, sh.eps, False)
        assert _depth_margin(x, sh.eps, True) >= one - 1e-15  # the worst of j = 1..4
        deeper += x["jw"] > 1
        jt = sh._tip_jacobian(x["q1"]) * sh.vmax
        grad = (jt[1] - x["slopew"] * jt[0]) * (x["jw"] * sh.dt)
        for i in (1, 2, 3):
            da = np.zeros(4)
            da[i] = 1e-5
            y = sh.predict(obs, a + da)
            if y["jw"] != x["jw"]:
                continue  # another sample became the shallowest: not differentiable there
            fd = (_depth_margin(y, sh.eps, True) - _depth_margin(x, sh.eps, True)) / 1e-5
            # the gradient drops dJ/dq (the tip velocity's change with the joints)
            assert fd == pytest.approx(grad[i], abs=5e-4, rel=0.1)
    assert deeper > 0
    env.close()


def test_clear_row_is_the_arm_clearance_linearised() -> None:
    """The optional ``clear`` row: the lowest clearance point's height above the reference
    surface at ``q1`` (the env's own clearance while the soil is untouched), its gradient
    d(-c)/da checked by finite differences on the in-plane joints."""
    env, states = _states("steep")
    assert "clear" in DEFAULT_RULES
    sh = Shield(env.unwrapped, margins={"clear": 1.0})
    u = env.unwrapped
    rng = np.random.default_rng(2)
    x0 = sh.predict(states[0], np.zeros(4))
    assert x0["clear"][0] == pytest.approx(u._clearance(u.pose_at(x0["q1"])), abs=1e-3)
    sh.clear_live = True  # the current soil (u.soil_surface): the same away from the dig
    assert sh.predict(states[0], np.zeros(4))["clear"][0] == pytest.approx(x0["clear"][0])
    sh.clear_live = False
    checked = 0
    for obs in states[::6]:
        a = rng.uniform(-0.8, 0.8, size=4)
        x = sh.predict(obs, a)
        c, dq = x["clear"]
        assert dq is not None and dq[0] == 0.0
        grad = -dq * sh.vmax * sh.dt
        for i in (1, 2, 3):
            da = np.zeros(4)
            da[i] = 1e-4
            fd = (-sh.predict(obs, a + da)["clear"][0] + c) / 1e-4
            assert fd == pytest.approx(grad[i], abs=2e-5, rel=2e-2)
            checked += 1
    env.close()
    assert checked >= 9


def test_clear_row_holds_the_margin_when_it_is_active() -> None:
    """With the margin set just above the clearance an action would leave, the projected
    action keeps the predicted clearance at the margin (to the depth rows' 10 um)."""
    env, states = _states("steep")
    obs, a = states[10], np.array([0.0, 0.6, -0.6, 0.6])
    probe = Shield(env.unwrapped, rules=("clear",), margins={"clear": 1.0})
    c = probe.predict(obs, a)["clear"][0]
    sh = Shield(env.unwrapped, rules=("clear",), margins={"clear": c + 0.002})
    out = sh.project(obs, a, new_episode=True)
    assert "clear" in sh.last["shield_rows"] and sh.last["shield_feasible"]
    assert not np.allclose(out, a)
    assert sh.predict(obs, out)["clear"][0] >= c + 0.002 - 2e-5
    env.close()
