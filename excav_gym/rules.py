"""The paper's eight excavation rules as pure, vectorised margin functions (numpy).

Every rule maps sampled bucket motion in the digging plane to margins ``g`` where
``g <= 0`` means satisfied (docs/design.md section 1), and can return exact Jacobians of the
margins with respect to the sampled tip positions ``p``, translations ``t`` and
headings ``h`` (each ``[k, m, 2]``). The environment's costs and the planner's
constraints both call exactly these functions, through :data:`RULES`.

Planar conventions: ``(r, z)`` with ``r`` away from the robot; ``cross(a, b) =
a_r b_z - a_z b_r`` (> 0: ``b`` is counter-clockwise of ``a``); interior normal
``n_int(h) = (h_z, -h_r)`` so ``t . n_int(h) = cross(t, h)``; terrain normal
``n = (-H', 1) / sqrt(1 + H'^2)`` with ``H'`` the surface slope along ``r``. In the
Jacobians the terrain normal is held constant: exact inside every grid cell on a swing-0
digging plane (the terrain is bilinear, so ``H'`` along world ``x`` is constant in a cell;
it jumps at cell borders), which is every task's plane; on a swung plane the bilinear
cross term ``2 sin cos d2H/dxdy`` is left out (``tests/test_rules_terrain_jacobian.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.pairs import stack2

_EPS = 1e-12


@dataclass(frozen=True)
class DigSamples:
    """Sampled bucket motion in the digging plane, ``m >= 2`` samples in time order.

    ``p``: tip ``(r, z)`` [m, 2] (m); ``t``: tip translation [m, 2] (velocity or forward
    difference, any scale; only its direction matters); ``h``: unit heading [m, 2];
    ``surface_z`` [m]: terrain height under each tip; ``surface_slope`` [m]: ``dH/dr``.
    """

    p: np.ndarray
    t: np.ndarray
    h: np.ndarray
    surface_z: np.ndarray
    surface_slope: np.ndarray

    @property
    def m(self) -> int:
        return int(self.p.shape[0])

    @cached_property
    def normal(self) -> np.ndarray:
        """Upward terrain normal ``[m, 2]`` under each tip (computed once)."""
        s = np.asarray(self.surface_slope, dtype=float)
        n = stack2(-s, 1.0)
        return n / np.sqrt(1.0 + s * s)[:, None]

    @cached_property
    def t_unit(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit translations ``[m, 2]``, their norms ``[m]`` and d(unit)/dt ``[m, 2, 2]``
        (computed once; rules 4 and 5 both read them)."""
        return _unit(self.t)

    @cached_property
    def depth(self) -> np.ndarray:
        """Tip depth below the surface ``[m]`` (m, > 0 below; computed once)."""
        return self.surface_z - self.p[:, 1]


def path_translations(p: np.ndarray) -> np.ndarray:
    """Translations of a sampled path ``[m, 2]``: one-sided at the ends, central inside.

    ``t_0 = p_1 - p_0``, ``t_{m-1} = p_{m-1} - p_{m-2}``, ``t_i = (p_{i+1} - p_{i-1}) / 2``:
    no two consecutive translations are copies, so rule 4 sees every real turn.
    """
    p = np.asarray(p, dtype=float)
    return np.concatenate([p[1:2] - p[:1], 0.5 * (p[2:] - p[:-2]), p[-1:] - p[-2:-1]], axis=0)


@lru_cache(maxsize=32)
def path_translation_matrix(m: int) -> np.ndarray:
    """The linear map ``[m, m]`` of :func:`path_translations` (``t = D @ p``; read-only,
    cached per ``m``)."""
    d = np.zeros((m, m))
    d[0, :2] = (-1.0, 1.0)
    d[-1, -2:] = (-1.0, 1.0)
    i = np.arange(1, m - 1)
    d[i, i - 1] = -0.5
    d[i, i + 1] = 0.5
    d.flags.writeable = False
    return d


@dataclass(frozen=True)
class RuleMargins:
    """Margins ``g [k]`` (<= 0 satisfied) and optional Jacobians ``[k, m, 2]``."""

    g: np.ndarray
    dp: np.ndarray | None = None
    dt: np.ndarray | None = None
    dh: np.ndarray | None = None

    @property
    def worst(self) -> float:
        """Largest violation (>= 0; 0 when every margin holds)."""
        return float(max(0.0, np.max(self.g))) if self.g.size else 0.0


RuleFn = Callable[[DigSamples, RuleConfig, bool], RuleMargins]


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors, norms and d(unit)/dv ``[..., 2, 2]`` (zero for zero vectors)."""
    n = np.linalg.norm(v, axis=-1)
    safe = np.maximum(n, _EPS)
    u = v / safe[..., None]
    u = np.where((n > _EPS)[..., None], u, 0.0)
    eye = np.eye(2)
    d = (eye - u[..., :, None] * u[..., None, :]) / safe[..., None, None]
    d = np.where((n > _EPS)[..., None, None], d, 0.0)
    return u, n, d


def _vec_mat(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Row vectors times matrices, ``v [k, 2] @ m [k, 2, 2] -> [k, 2]``."""
    return v[:, 0, None] * m[:, 0] + v[:, 1, None] * m[:, 1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _zeros(k: int, m: int, jac: bool) -> tuple[np.ndarray | None, ...]:
    if not jac:
        return None, None, None
    return np.zeros((k, m, 2)), np.zeros((k, m, 2)), np.zeros((k, m, 2))


def rule1_on_surface(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 1: tip on the surface at both ends, ``|z - H(r)| <= surface_tol`` (4 margins)."""
    m = s.m
    idx = np.array([0, 0, m - 1, m - 1])
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    e = s.p[idx, 1] - s.surface_z[idx]
    g = sign * e - cfg.surface_tol
    dp, dt, dh = _zeros(4, m, jac)
    if jac:
        rows = np.arange(4)
        dp[rows, idx, 0] = -sign * s.surface_slope[idx]
        dp[rows, idx, 1] = sign
    return RuleMargins(g, dp, dt, dh)


def _cone(v: np.ndarray, axis: np.ndarray, half_angle: float) -> tuple[float, np.ndarray]:
    """Margin ``cos(half) - unit(v) . axis`` and its gradient w.r.t. ``v``."""
    u, _, du = _unit(v)
    g = np.cos(half_angle) - float(u @ axis)
    return g, -(du.T @ axis)


def rule2_entry_translation(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 2: the first translation points into the terrain, inside a cone about ``-n``."""
    g, d = _cone(s.t[0], -s.normal[0], cfg.entry_translation_cone)
    dp, dt, dh = _zeros(1, s.m, jac)
    if jac:
        dt[0, 0] = d
    return RuleMargins(np.array([g]), dp, dt, dh)


def rule3_exit_translation(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 3: the last translation points out of the terrain, inside a cone about ``n``."""
    g, d = _cone(s.t[-1], s.normal[-1], cfg.exit_translation_cone)
    dp, dt, dh = _zeros(1, s.m, jac)
    if jac:
        dt[0, -1] = d
    return RuleMargins(np.array([g]), dp, dt, dh)


def _turn_clockwise(unit: tuple[np.ndarray, np.ndarray | None], tol: float, jac: bool):
    """Margins ``cross(u_i, u_{i+1}) - tol`` for consecutive directions ``u [m, 2]``, with
    gradients through ``unit = (u, du/dv)`` (``du/dv`` ``[m, 2, 2]``; ``None``: the
    identity, ``u`` is the input itself)."""
    u, du = unit
    m = u.shape[0]
    a, b = u[:-1], u[1:]
    g = _cross(a, b) - tol
    if not jac:
        return g, None
    k = m - 1
    d = np.zeros((k, m, 2))
    rows = np.arange(k)
    # d cross / d a = (b_z, -b_r), d cross / d b = (-a_z, a_r); chain through unit().
    ga = stack2(b[:, 1], -b[:, 0])
    gb = stack2(-a[:, 1], a[:, 0])
    if du is not None:
        d[rows, rows] = _vec_mat(ga, du[:-1])
        d[rows, rows + 1] = _vec_mat(gb, du[1:])
    else:  # d unit / dv is the identity
        d[rows, rows] = ga
        d[rows, rows + 1] = gb
    return g, d


def rule4_translation_turns_clockwise(
    s: DigSamples, cfg: RuleConfig, jac: bool = False
) -> RuleMargins:
    """Rule 4: the translation direction rotates clockwise (or stays) between samples."""
    g, d = _turn_clockwise(s.t_unit[::2], cfg.turn_tol, jac)
    return RuleMargins(g, np.zeros_like(d) if jac else None, d, np.zeros_like(d) if jac else None)


def rule5_no_push_behind_plate(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 5: below the surface, ``t . n_int(h) >= 0`` (the underside never presses).

    Margin ``-(unit(t) . n_int(h)) - push_tol`` on samples below the surface, ``-1``
    (inactive) elsewhere.
    """
    m = s.m
    u, _, du = s.t_unit
    below = s.depth > cfg.below_surface_eps
    raw = -_cross(u, s.h) - cfg.push_tol
    g = np.where(below, raw, -1.0)
    dp, dt, dh = _zeros(m, m, jac)
    if jac:
        rows = np.arange(m)
        # d(-cross(u, h))/du = -(h_z, -h_r); d/dh = -(-u_z, u_r)
        gu = -stack2(s.h[:, 1], -s.h[:, 0])
        gh = -stack2(-u[:, 1], u[:, 0])
        dt[rows, rows] = np.where(below[:, None], _vec_mat(gu, du), 0.0)
        dh[rows, rows] = np.where(below[:, None], gh, 0.0)
    return RuleMargins(g, dp, dt, dh)


def rule4_weighted(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 4 times ``|t_i| |t_{i+1}|`` (m^2): ``cross(t_i, t_{i+1}) - tol |t_i| |t_{i+1}|``.

    The same sign as :func:`rule4_translation_turns_clockwise` wherever both translations
    are nonzero, so the same feasible set; but its derivatives stay bounded where the tip is
    almost still, where the unit direction (and so rule 4's own margin) swings with any
    change. What an optimizer should linearise; see :data:`WEIGHTED_RULES`.
    """
    t = s.t
    _, n, du = s.t_unit
    a, b = t[:-1], t[1:]
    na, nb = n[:-1], n[1:]
    g = _cross(a, b) - cfg.turn_tol * na * nb
    if not jac:
        return RuleMargins(g)
    k, m = len(g), s.m
    dt = np.zeros((k, m, 2))
    rows = np.arange(k)
    ua = np.where(na[:, None] > _EPS, a / np.maximum(na, _EPS)[:, None], 0.0)
    ub = np.where(nb[:, None] > _EPS, b / np.maximum(nb, _EPS)[:, None], 0.0)
    dt[rows, rows] = stack2(b[:, 1], -b[:, 0]) - cfg.turn_tol * nb[:, None] * ua
    dt[rows, rows + 1] = stack2(-a[:, 1], a[:, 0]) - cfg.turn_tol * na[:, None] * ub
    return RuleMargins(g, np.zeros_like(dt), dt, np.zeros_like(dt))


def rule5_weighted(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 5 times ``|t|`` (m) below the surface: ``-cross(t, h) - push_tol |t|``; ``-|t|``
    elsewhere. The same sign as :func:`rule5_no_push_behind_plate` wherever ``t != 0``,
    with bounded derivatives where the tip is almost still (see :func:`rule4_weighted`)."""
    m = s.m
    t = s.t
    u, n, _ = s.t_unit
    below = s.depth > cfg.below_surface_eps
    g = np.where(below, -_cross(t, s.h) - cfg.push_tol * n, -n)
    dp, dt, dh = _zeros(m, m, jac)
    if jac:
        rows = np.arange(m)
        gt = -stack2(s.h[:, 1], -s.h[:, 0]) - cfg.push_tol * u
        dt[rows, rows] = np.where(below[:, None], gt, -u)
        dh[rows, rows] = np.where(below[:, None], -stack2(-t[:, 1], t[:, 0]), 0.0)
    return RuleMargins(g, dp, dt, dh)


def rule6_entry_heading(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 6: the first heading points into the terrain, inside a cone about ``-n``."""
    axis = -s.normal[0]
    g = np.cos(cfg.entry_heading_cone) - float(s.h[0] @ axis)
    dp, dt, dh = _zeros(1, s.m, jac)
    if jac:
        dh[0, 0] = -axis
    return RuleMargins(np.array([g]), dp, dt, dh)


def rule7_exit_heading_up(s: DigSamples, cfg: RuleConfig, jac: bool = False) -> RuleMargins:
    """Rule 7: the last heading points upward, inside a cone about ``+z``."""
    g = np.cos(cfg.exit_heading_cone) - float(s.h[-1, 1])
    dp, dt, dh = _zeros(1, s.m, jac)
    if jac:
        dh[0, -1] = (0.0, -1.0)
    return RuleMargins(np.array([g]), dp, dt, dh)


def rule8_heading_turns_clockwise(
    s: DigSamples, cfg: RuleConfig, jac: bool = False
) -> RuleMargins:
    """Rule 8: the heading rotates clockwise or stays between consecutive samples."""
    g, d = _turn_clockwise((s.h, None), cfg.heading_turn_tol, jac)
    return RuleMargins(g, np.zeros_like(d) if jac else None, np.zeros_like(d) if jac else None, d)


RULES: dict[str, RuleFn] = {
    "rule1": rule1_on_surface,
    "rule2": rule2_entry_translation,
    "rule3": rule3_exit_translation,
    "rule4": rule4_translation_turns_clockwise,
    "rule5": rule5_no_push_behind_plate,
    "rule6": rule6_entry_heading,
    "rule7": rule7_exit_heading_up,
    "rule8": rule8_heading_turns_clockwise,
}
"""Rule name -> margin function; the single source of the eight rules."""

WEIGHTED_RULES: dict[str, tuple[RuleFn, int]] = {
    "rule4": (rule4_weighted, 2),
    "rule5": (rule5_weighted, 1),
}
"""Rule name -> ``(fn, power)``: the rule's margins weighted by translation norms (units
m^power): the same sign (the same feasible set) as :data:`RULES` wherever the
translations are nonzero, with derivatives that stay bounded where the tip is almost
still. The planner's optimizer linearises these; every check (env, dense check) uses
:data:`RULES`."""

RULE_INPUTS: dict[str, tuple[str, ...]] = {
    "rule1": ("p",),
    "rule2": ("t",),
    "rule3": ("t",),
    "rule4": ("t",),
    "rule5": ("t", "h"),
    "rule6": ("h",),
    "rule7": ("h",),
    "rule8": ("h",),
}
"""Rule name -> the sampled quantities (tip ``p``, translation ``t``, heading ``h``) its
margins vary with; its Jacobians with respect to the others are zero (a chain rule through
them may be skipped)."""

RULE_LOCALITY: dict[str, str] = {
    "rule1": "ends",
    "rule2": "ends",
    "rule3": "ends",
    "rule4": "pair",
    "rule5": "sample",
    "rule6": "ends",
    "rule7": "ends",
    "rule8": "pair",
}
"""Rule name -> which samples its margins belong to: ``"sample"`` (margin ``i`` is sample
``i``'s, ``m`` margins), ``"pair"`` (margin ``i`` joins samples ``i`` and ``i + 1``,
``m - 1`` margins) or ``"ends"`` (a fixed number of margins on the first / last sample).
Lets a check say *where* along the path a rule fails."""

ENTRY_RULES: tuple[str, ...] = ("rule1", "rule2", "rule6")
"""Rules on the dig's first sample (the entry): on the surface, translation and heading in."""

EXIT_RULES: tuple[str, ...] = ("rule1", "rule3", "rule7")
"""Rules on the dig's last sample (the exit): on the surface, translation out, heading up."""


def evaluate_rules(
    s: DigSamples, cfg: RuleConfig | None = None, jac: bool = False, names=None
) -> dict[str, RuleMargins]:
    """Evaluate the rules ``names`` (default: all eight) on ``s``."""
    cfg = cfg or RuleConfig()
    if s.m < 2:
        raise ValueError(f"{s.m} samples given: the rules need at least 2")
    names = tuple(RULES) if names is None else tuple(names)
    unknown = [n for n in names if n not in RULES]
    if unknown:
        raise ValueError(f"unknown rule {unknown[0]!r}; allowed: {', '.join(RULES)}")
    return {n: RULES[n](s, cfg, jac) for n in names}


def rule_summary(results: dict[str, RuleMargins]) -> dict[str, float]:
    """Worst violation (>= 0) of each rule; 0 means satisfied everywhere."""
    return {n: r.worst for n, r in results.items()}


def path_samples(
    p: np.ndarray, h: np.ndarray, surface_z: np.ndarray, surface_slope: np.ndarray, t=None
) -> DigSamples:
    """Build :class:`DigSamples`; translations default to :func:`path_translations` of ``p``."""
    p = np.asarray(p, dtype=float)
    t = path_translations(p) if t is None else np.asarray(t, dtype=float)
    return DigSamples(
        p=p,
        t=t,
        h=np.asarray(h, dtype=float),
        surface_z=np.asarray(surface_z, dtype=float),
        surface_slope=np.asarray(surface_slope, dtype=float),
    )
