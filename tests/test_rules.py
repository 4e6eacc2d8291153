"""Tests of excav_gym.rules: the paper's eight rules as margins (g <= 0 satisfied).

A hand-built valid scoop on flat terrain z = 0 (tip path r = 0.6 + 0.1 cos s,
z = -0.05 sin s, s = 0..pi: enters at r = 0.7 going straight down, moves toward the robot,
leaves at r = 0.5 going straight up; heading 10 degrees counter-clockwise of the
translation) satisfies every rule. Each rule is then broken by a modification that
leaves the seven others satisfied, and the worst margin is checked against its closed
form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from excav_gym.config import RuleConfig
from excav_gym.rules import (
    ENTRY_RULES,
    EXIT_RULES,
    RULE_INPUTS,
    RULE_LOCALITY,
    RULES,
    WEIGHTED_RULES,
    DigSamples,
    evaluate_rules,
    path_samples,
    path_translation_matrix,
    path_translations,
    rule_summary,
)

CFG = RuleConfig()
DEG = math.pi / 180.0
NAMES = tuple(f"rule{i}" for i in range(1, 9))
M = 41
K = 20  # a mid-path sample (s = pi / 2, the deepest point)


def _dirs(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _angle(v: np.ndarray) -> np.ndarray:
    return np.unwrap(np.arctan2(v[..., 1], v[..., 0]))


@dataclass
class Scoop:
    """Tip path ``p``, analytic translation ``t`` and heading angles ``ha`` (rad)."""

    p: np.ndarray
    t: np.ndarray
    ha: np.ndarray

    @property
    def t_angle(self) -> np.ndarray:
        return _angle(self.t)

    def samples(self, surface_z=None, surface_slope=None) -> DigSamples:
        m = len(self.p)
        sz = np.zeros(m) if surface_z is None else surface_z
        ss = np.zeros(m) if surface_slope is None else surface_slope
        return path_samples(self.p, _dirs(self.ha), sz, ss, t=self.t)

    def copy(self) -> Scoop:
        return Scoop(self.p.copy(), self.t.copy(), self.ha.copy())


def scoop(m: int = M, lead: float = 10 * DEG, surface_slope: float = 0.0) -> Scoop:
    """The valid scoop; on a planar slope the ellipse is sheared onto the surface."""
    s = np.linspace(0.0, math.pi, m)
    r = 0.6 + 0.1 * np.cos(s)
    z = surface_slope * (r - 0.6) - 0.05 * np.sin(s)
    dr = -0.1 * np.sin(s)
    t = np.stack([dr, surface_slope * dr - 0.05 * np.cos(s)], axis=-1)
    p = np.stack([r, z], axis=-1)
    return Scoop(p, t, _angle(t) + lead)


def summary(s: DigSamples, cfg: RuleConfig = CFG) -> dict[str, float]:
    return rule_summary(evaluate_rules(s, cfg))


def assert_only(summ: dict[str, float], broken: str) -> None:
    assert summ[broken] > 0, summ
    others = {n: v for n, v in summ.items() if n != broken}
    assert all(v == 0.0 for v in others.values()), summ


# ------------------------------------------------------------------- registry
def test_registry_has_exactly_the_eight_rules() -> None:
    assert tuple(RULES) == NAMES
    assert ENTRY_RULES == ("rule1", "rule2", "rule6")
    assert EXIT_RULES == ("rule1", "rule3", "rule7")
    res = evaluate_rules(scoop().samples())
    assert tuple(res) == NAMES
    assert evaluate_rules(scoop().samples(), names=["rule5", "rule2"]).keys() == {"rule5", "rule2"}


def test_unknown_rule_name_raises() -> None:
    with pytest.raises(ValueError, match="unknown rule 'rule9'"):
        evaluate_rules(scoop().samples(), names=["rule1", "rule9"])


def test_fewer_than_two_samples_raise() -> None:
    sc = scoop()
    one = path_samples(sc.p[:1], _dirs(sc.ha[:1]), np.zeros(1), np.zeros(1), t=sc.t[:1])
    with pytest.raises(ValueError, match="1 samples"):
        evaluate_rules(one)


def test_margin_shapes() -> None:
    res = evaluate_rules(scoop().samples(), jac=True)
    sizes = {n: r.g.shape for n, r in res.items()}
    assert sizes == {
        "rule1": (4,),
        "rule2": (1,),
        "rule3": (1,),
        "rule4": (M - 1,),
        "rule5": (M,),
        "rule6": (1,),
        "rule7": (1,),
        "rule8": (M - 1,),
    }
    for n, r in res.items():
        for d in (r.dp, r.dt, r.dh):
            assert d.shape == (len(r.g), M, 2), n


# ------------------------------------------------------------------- the valid scoop
def test_valid_scoop_satisfies_every_rule() -> None:
    sc = scoop()
    ta = sc.t_angle
    assert ta[0] == pytest.approx(-90 * DEG) and ta[-1] == pytest.approx(-270 * DEG)
    assert np.all(np.diff(ta) < 0) and np.all(np.diff(sc.ha) < 0)
    summ = summary(sc.samples())
    assert summ == {n: 0.0 for n in NAMES}


def test_valid_scoop_with_path_translations() -> None:
    sc = scoop()
    t = path_translations(sc.p)
    ha = _angle(t) + 10 * DEG
    s = path_samples(sc.p, _dirs(ha), np.zeros(M), np.zeros(M))
    np.testing.assert_array_equal(s.t, t)
    assert summary(s) == {n: 0.0 for n in NAMES}


def test_valid_scoop_on_a_slope() -> None:
    k = math.tan(20 * DEG)
    sc = scoop(surface_slope=k)
    r = sc.p[:, 0]
    s = sc.samples(surface_z=k * (r - 0.6), surface_slope=np.full(M, k))
    assert summary(s) == {n: 0.0 for n in NAMES}


def test_valid_scoop_margins_hand_computed() -> None:
    res = evaluate_rules(scoop().samples())
    # entry translation straight down, exit straight up: cos(75) - 1
    assert res["rule2"].g[0] == pytest.approx(math.cos(75 * DEG) - 1.0)
    assert res["rule3"].g[0] == pytest.approx(math.cos(75 * DEG) - 1.0)
    # entry heading 10 deg off down; exit heading 10 deg off up
    assert res["rule6"].g[0] == pytest.approx(math.cos(75 * DEG) - math.cos(10 * DEG))
    assert res["rule7"].g[0] == pytest.approx(math.cos(60 * DEG) - math.cos(10 * DEG))
    # below the surface the heading leads the translation by 10 deg: -sin(10); ends inactive
    g5 = res["rule5"].g
    np.testing.assert_allclose(g5[1:-1], -math.sin(10 * DEG), atol=1e-12)
    assert g5[0] == -1.0 and g5[-1] == -1.0
    # rule 1: |z - H| = 0 at both ends, so the margins are -surface_tol
    np.testing.assert_allclose(res["rule1"].g, -CFG.surface_tol, atol=1e-15)


# ------------------------------------------------------------------- breaking one rule
def _local_step(sc: Scoop, k: int = K) -> float:
    """Clockwise turn (rad, > 0) of the translation from sample k-1 to k."""
    ta = sc.t_angle
    step = ta[k - 1] - ta[k]
    assert 0 < step < 5 * DEG
    return float(step)


def _set_t_angle(sc: Scoop, i: int, angle: float) -> None:
    sc.t[i] = 0.05 * _dirs(np.array(angle))


def test_break_rule1_last_sample_above() -> None:
    sc = scoop()
    sc.p[-1, 1] += 0.01
    summ = summary(sc.samples())
    assert_only(summ, "rule1")
    assert summ["rule1"] == pytest.approx(0.01 - CFG.surface_tol)


def test_break_rule1_first_sample_below() -> None:
    sc = scoop()
    sc.p[0, 1] -= 0.01  # now below the surface: rule 5 sees it, and it holds there
    summ = summary(sc.samples())
    assert_only(summ, "rule1")
    assert summ["rule1"] == pytest.approx(0.01 - CFG.surface_tol)


def test_break_rule2_entry_translation_nearly_horizontal() -> None:
    sc = scoop()
    _set_t_angle(sc, 0, -10 * DEG)  # 80 deg from straight down; still clockwise of t[1]
    summ = summary(sc.samples())
    assert_only(summ, "rule2")
    assert summ["rule2"] == pytest.approx(math.cos(75 * DEG) - math.cos(80 * DEG))


def test_break_rule3_exit_translation_nearly_horizontal() -> None:
    sc = scoop()
    _set_t_angle(sc, M - 1, -350 * DEG)  # +10 deg: 80 deg from up; clockwise of t[-2]
    summ = summary(sc.samples())
    assert_only(summ, "rule3")
    assert summ["rule3"] == pytest.approx(math.cos(75 * DEG) - math.cos(80 * DEG))


def test_break_rule4_counter_clockwise_translation_wiggle() -> None:
    sc = scoop()
    step = _local_step(sc)
    # turn t[K] counter-clockwise past t[K-1] by 2 deg; the heading still leads it
    _set_t_angle(sc, K, sc.t_angle[K] + step + 2 * DEG)
    summ = summary(sc.samples())
    assert_only(summ, "rule4")
    assert summ["rule4"] == pytest.approx(math.sin(2 * DEG) - CFG.turn_tol)


def test_break_rule5_heading_clockwise_of_translation_below() -> None:
    sc = scoop()
    # from sample K on, the heading trails the translation by 5 deg (a clockwise jump of
    # 15 deg keeps rule 8; the exit heading, 5 deg past up, keeps rule 7)
    sc.ha[K:] = sc.t_angle[K:] - 5 * DEG
    s = sc.samples()
    summ = summary(s)
    assert_only(summ, "rule5")
    assert summ["rule5"] == pytest.approx(math.sin(5 * DEG))
    g5 = evaluate_rules(s, names=["rule5"])["rule5"].g
    assert np.all(g5[K:-1] > 0) and np.all(g5[:K] < 0) and g5[-1] == -1.0


def test_break_rule6_entry_heading_nearly_horizontal() -> None:
    sc = scoop()
    sc.ha[0] = -5 * DEG  # 85 deg from down; counter-clockwise of ha[1], so rule 8 holds
    summ = summary(sc.samples())
    assert_only(summ, "rule6")
    assert summ["rule6"] == pytest.approx(math.cos(75 * DEG) - math.cos(85 * DEG))


def test_break_rule7_exit_heading_too_flat() -> None:
    sc = scoop()
    sc.ha[-1] = -340 * DEG  # +20 deg: h_z = sin(20) < cos(60); clockwise of ha[-2]
    summ = summary(sc.samples())
    assert_only(summ, "rule7")
    assert summ["rule7"] == pytest.approx(math.cos(60 * DEG) - math.sin(20 * DEG))


def test_break_rule8_counter_clockwise_heading_wiggle() -> None:
    sc = scoop()
    step = sc.ha[K - 1] - sc.ha[K]
    sc.ha[K] += step + 2 * DEG  # leads the translation even more: rule 5 still holds
    summ = summary(sc.samples())
    assert_only(summ, "rule8")
    assert summ["rule8"] == pytest.approx(math.sin(2 * DEG) - CFG.heading_turn_tol)


@pytest.mark.parametrize(
    "rule, field, value",
    [
        ("rule1", "surface_tol", 0.011),
        ("rule4", "turn_tol", math.sin(3 * DEG)),
        ("rule5", "push_tol", math.sin(6 * DEG)),
        ("rule8", "heading_turn_tol", math.sin(3 * DEG)),
    ],
)
def test_tolerances_relax_their_rule(rule: str, field: str, value: float) -> None:
    sc = scoop()
    if rule == "rule1":
        sc.p[-1, 1] += 0.01
    elif rule == "rule4":
        _set_t_angle(sc, K, sc.t_angle[K] + _local_step(sc) + 2 * DEG)
    elif rule == "rule5":
        sc.ha[K:] = sc.t_angle[K:] - 5 * DEG
    else:
        sc.ha[K] += sc.ha[K - 1] - sc.ha[K] + 2 * DEG
    s = sc.samples()
    assert summary(s)[rule] > 0
    assert summary(s, replace(CFG, **{field: value})) == {n: 0.0 for n in NAMES}


# ------------------------------------------------------------------- rule 5 details
def test_rule5_ignored_above_the_surface() -> None:
    sc = scoop()
    sc.ha[K:] = sc.t_angle[K:] - 5 * DEG  # the rule-5 breaker above
    sz = np.zeros(M)
    sz[K:-1] = sc.p[K:-1, 1] - 0.01  # the surface 1 cm below the tip from sample K on
    res = evaluate_rules(sc.samples(surface_z=sz))
    assert rule_summary(res) == {n: 0.0 for n in NAMES}
    np.testing.assert_array_equal(res["rule5"].g[K:], -1.0)


def test_rule5_shallower_than_below_surface_eps_is_above() -> None:
    sc = scoop()
    sc.ha[K:] = sc.t_angle[K:] - 5 * DEG
    sz = np.zeros(M)
    sz[K:-1] = sc.p[K:-1, 1] + 0.5 * CFG.below_surface_eps
    assert summary(sc.samples(surface_z=sz))["rule5"] == 0.0
    sz[K:-1] = sc.p[K:-1, 1] + 2.0 * CFG.below_surface_eps
    assert summary(sc.samples(surface_z=sz))["rule5"] == pytest.approx(math.sin(5 * DEG))


def test_pure_penetration_is_allowed() -> None:
    sc = scoop(lead=0.0)  # heading along the translation everywhere
    s = sc.samples()
    res = evaluate_rules(s)
    np.testing.assert_allclose(res["rule5"].g[1:-1], 0.0, atol=1e-12)
    summ = rule_summary(res)
    assert summ["rule5"] <= 1e-12
    assert all(summ[n] == 0.0 for n in NAMES if n != "rule5")
    # t along h with any length (translation magnitude does not matter)
    s2 = replace(s, t=3.7 * s.h)
    np.testing.assert_allclose(evaluate_rules(s2, names=["rule5"])["rule5"].g[1:-1], 0, atol=1e-12)


def test_rule5_sign_convention() -> None:
    # plate flat, tip toward the robot (h = (-1, 0)): interior normal is up. Moving up
    # (t = (0, 1)) is allowed; moving down presses the underside into the soil.
    h = np.array([[-1.0, 0.0], [-1.0, 0.0]])
    p = np.array([[0.6, -0.03], [0.59, -0.03]])
    for t_dir, expected in (((0.0, 1.0), -1.0), ((0.0, -1.0), 1.0), ((-1.0, 0.0), 0.0)):
        t = np.array([t_dir, t_dir]) * 0.02
        s = path_samples(p, h, np.zeros(2), np.zeros(2), t=t)
        g = evaluate_rules(s, names=["rule5"])["rule5"].g
        np.testing.assert_allclose(g, expected, atol=1e-15)


# ------------------------------------------------------------------- slopes use the terrain normal
def _two(t0, h0, t1=(0.0, 1.0), h1=(0.0, 1.0), slope_=0.0) -> DigSamples:
    p = np.array([[0.7, 0.0], [0.6, 0.0]])
    a0 = np.array(t0, dtype=float)
    b0 = np.array(h0, dtype=float)
    t = np.stack([a0, np.array(t1, dtype=float)])
    h = np.stack([b0, np.array(h1, dtype=float)])
    return path_samples(p, h, np.zeros(2), np.full(2, slope_), t=t)


def test_entry_cones_use_the_terrain_normal() -> None:
    d = _dirs(np.array(-150 * DEG))  # 60 deg from straight down, toward the robot
    k = math.tan(40 * DEG)  # rising away from the robot: -n points at -50 deg
    flat_res = evaluate_rules(_two(d, d), names=["rule2", "rule6"])
    slope_res = evaluate_rules(_two(d, d, slope_=k), names=["rule2", "rule6"])
    for name in ("rule2", "rule6"):
        assert flat_res[name].g[0] == pytest.approx(math.cos(75 * DEG) - math.cos(60 * DEG))
        assert slope_res[name].g[0] == pytest.approx(math.cos(75 * DEG) - math.cos(100 * DEG))
        assert flat_res[name].worst == 0.0 and slope_res[name].worst > 0
    # and the other way round: nearly horizontal (-10 deg) is outside on flat terrain
    # but 40 deg from -n on the slope
    e = _dirs(np.array(-10 * DEG))
    for name in ("rule2", "rule6"):
        assert evaluate_rules(_two(e, e), names=[name])[name].worst > 0
        g = evaluate_rules(_two(e, e, slope_=k), names=[name])[name].g[0]
        assert g == pytest.approx(math.cos(75 * DEG) - math.cos(40 * DEG))


def test_exit_translation_cone_uses_the_terrain_normal() -> None:
    d = _dirs(np.array(160 * DEG))  # 70 deg from up, toward the robot
    k = math.tan(-40 * DEG)  # falling away from the robot: n points at 50 deg
    up = (0.0, -1.0)
    g_flat = evaluate_rules(_two(up, up, t1=d), names=["rule3"])["rule3"].g[0]
    g_slope = evaluate_rules(_two(up, up, t1=d, slope_=k), names=["rule3"])["rule3"].g[0]
    assert g_flat == pytest.approx(math.cos(75 * DEG) - math.cos(70 * DEG))
    assert g_slope == pytest.approx(math.cos(75 * DEG) - math.cos(110 * DEG))


def test_terrain_normal_of_samples() -> None:
    k = math.tan(30 * DEG)
    s = _two((0, -1), (0, -1), slope_=k)
    np.testing.assert_allclose(s.normal, [[-0.5, math.sqrt(3) / 2]] * 2, atol=1e-15)
    np.testing.assert_allclose(s.depth, [0.0, 0.0])


# ------------------------------------------------------------------- Jacobians
def test_jacobians_match_central_differences() -> None:
    rng = np.random.default_rng(5)
    k = math.tan(10 * DEG)
    z0 = 0.004
    sc = scoop(m=12, surface_slope=k)
    sc.p[:, 1] += z0
    sc.p += rng.normal(scale=1e-3, size=sc.p.shape)
    sc.t += rng.normal(scale=5e-3, size=sc.t.shape)
    h = _dirs(sc.ha) + rng.normal(scale=1e-2, size=sc.t.shape)  # not unit: still exact

    def build(p, t, h):
        sz = z0 + k * (p[:, 0] - 0.6)  # planar terrain: H(r) and a constant slope
        return path_samples(p, h, sz, np.full(len(p), k), t=t)

    base = build(sc.p, sc.t, h)
    depth = base.depth
    assert np.abs(depth - CFG.below_surface_eps).min() > 1e-5  # rule 5's mask is stable
    assert summary(base) == {n: 0.0 for n in NAMES}  # still a valid scoop
    res = evaluate_rules(base, jac=True)
    eps = 1e-6
    arrays = {"dp": sc.p, "dt": sc.t, "dh": h}
    for name, r in res.items():
        for key, arr in arrays.items():
            fd = np.zeros_like(getattr(r, key))
            for i in range(arr.shape[0]):
                for c in range(2):
                    args_up = {"p": sc.p.copy(), "t": sc.t.copy(), "h": h.copy()}
                    args_dn = {"p": sc.p.copy(), "t": sc.t.copy(), "h": h.copy()}
                    field = key[1]
                    args_up[field][i, c] += eps
                    args_dn[field][i, c] -= eps
                    g_up = RULES[name](build(**args_up), CFG, False).g
                    g_dn = RULES[name](build(**args_dn), CFG, False).g
                    fd[:, i, c] = (g_up - g_dn) / (2 * eps)
            np.testing.assert_allclose(
                getattr(r, key), fd, rtol=1e-6, atol=1e-7, err_msg=f"{name} {key}"
            )


def test_path_translations_are_central_inside_and_one_sided_at_the_ends() -> None:
    p = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 1.0], [6.0, 3.0]])
    t = path_translations(p)
    np.testing.assert_allclose(t, [[1, 0], [1.5, 0.5], [2.5, 1.5], [3, 2]])
    np.testing.assert_allclose(path_translation_matrix(4) @ p, t)


def test_rule_inputs_name_every_quantity_a_rule_varies_with() -> None:
    """:data:`RULE_INPUTS` is a fact about the margins: moving any quantity a rule does not
    list leaves its margins unchanged, and its returned Jacobian there is zero."""
    rng = np.random.default_rng(11)
    k = math.tan(8 * DEG)
    sc = scoop(m=10, surface_slope=k)
    h = _dirs(sc.ha)

    def build(p, t, h):
        return path_samples(p, h, 0.002 + k * (p[:, 0] - 0.6), np.full(len(p), k), t=t)

    base = {"p": sc.p, "t": sc.t, "h": h}
    res = evaluate_rules(build(**base), jac=True)
    assert set(RULE_INPUTS) == set(RULES)
    for name, inputs in RULE_INPUTS.items():
        for field in "pth":
            moved = dict(base, **{field: base[field] + rng.normal(scale=1e-7, size=(10, 2))})
            changed = not np.array_equal(RULES[name](build(**moved), CFG, False).g, res[name].g)
            assert changed == (field in inputs), (name, field)
            if field not in inputs:
                assert not np.any(getattr(res[name], "d" + field)), (name, field)


@pytest.mark.parametrize("m", [7, 12])
def test_rule_locality_is_a_fact_about_the_margins(m: int) -> None:
    """:data:`RULE_LOCALITY`: a per-sample rule has ``m`` margins and moving sample ``j``
    changes only margins near ``j``; a pair rule has ``m - 1``; an end rule's margins do
    not change when an interior sample moves."""
    rng = np.random.default_rng(5)
    sc = scoop(m=m)
    h = _dirs(sc.ha)

    def build(p, t, h):
        return path_samples(p, h, np.full(len(p), 0.002), np.zeros(len(p)), t=t)

    assert set(RULE_LOCALITY) == set(RULES)
    base = {"p": sc.p, "t": sc.t, "h": h}
    j = m // 2
    for name, loc in RULE_LOCALITY.items():
        g0 = RULES[name](build(**base), CFG, False).g
        assert len(g0) == {"sample": m, "pair": m - 1}.get(loc, len(g0)), name
        touched = set()
        for field in "th":
            moved = {k: v.copy() for k, v in base.items()}
            moved[field][j] += rng.normal(scale=1e-3, size=2)
            g = RULES[name](build(**moved), CFG, False).g
            touched |= set(np.flatnonzero(g != g0).tolist())
        allowed = {"sample": {j}, "pair": {j - 1, j}, "ends": set()}[loc]
        assert touched <= allowed, (name, touched)


def _perturbed_scoop(seed: int, m: int = 12):
    rng = np.random.default_rng(seed)
    k = math.tan(10 * DEG)
    sc = scoop(m=m, surface_slope=k)
    sc.p[:, 1] += 0.004
    t = sc.t + rng.normal(scale=5e-2, size=sc.t.shape)  # wiggles: both signs of rules 4, 5
    t[m // 2] *= 1e-4  # the tip almost still at one sample
    h = _dirs(sc.ha + rng.normal(scale=0.3, size=m))

    def build(p, t, h):
        return path_samples(p, h, 0.004 + k * (p[:, 0] - 0.6), np.full(len(p), k), t=t)

    return sc, t, h, build


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_weighted_rules_have_the_rules_signs(seed: int) -> None:
    """:data:`WEIGHTED_RULES`: the same feasible set as the rules (sign for sign) on a
    scoop that breaks rules 4 and 5 at some samples, one of them almost still."""
    sc, t, h, build = _perturbed_scoop(seed)
    s = build(sc.p, t, h)
    for name, (fn, _) in WEIGHTED_RULES.items():
        g, gw = RULES[name](s, CFG, False).g, fn(s, CFG, False).g
        assert (g > 0).any() and (g <= 0).any(), name  # the check can fail either way
        np.testing.assert_array_equal(np.sign(gw), np.sign(g), err_msg=name)


def test_weighted_rules_jacobians_match_central_differences() -> None:
    sc, t, h, build = _perturbed_scoop(3)
    base = build(sc.p, t, h)
    assert np.abs(base.depth - CFG.below_surface_eps).min() > 1e-5  # rule 5's mask is stable
    eps = 1e-7
    for name, (fn, _) in WEIGHTED_RULES.items():
        r = fn(base, CFG, True)
        for key, arr in {"dt": t, "dh": h}.items():
            fd = np.zeros_like(getattr(r, key))
            for i in range(arr.shape[0]):
                for c in range(2):
                    args = [{"p": sc.p, "t": t.copy(), "h": h.copy()} for _ in range(2)]
                    args[0][key[1]][i, c] += eps
                    args[1][key[1]][i, c] -= eps
                    fd[:, i, c] = (fn(build(**args[0]), CFG, False).g
                                   - fn(build(**args[1]), CFG, False).g) / (2 * eps)
            np.testing.assert_allclose(getattr(r, key), fd, rtol=1e-5, atol=1e-8,
                                       err_msg=f"{name} {key}")
        assert not np.any(r.dp), name
