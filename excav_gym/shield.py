"""A rule shield: the policy's action projected, one step ahead, onto the set that keeps
rules 4, 5 and 8 (the rules on the motion inside the soil), keeps the tip in the soil
where a step would leave it sideways (``stay``) or short of the K_bf band (``fill``),
keeps it out once the dig is done (``out``) and the arm above the surface (``clear``).

At each decision the shield predicts the next sample from the observation: joints
``q1 = q + dt * vmax * a`` (the action is a joint-velocity command), the tip translation
``t1 = J_tip(q) vmax a`` (in-plane tip Jacobian, closed form), the heading ``h1`` at
``q1``, and whether the tip is below the reference surface there. It evaluates the
rules' margins with their exact Jacobians (:data:`excav_gym.rules.RULES`, ``jac=True``;
``dt``/``dh`` chained through ``dt1/da = J diag(vmax)`` and ``dh1/da = h1' * dphi/dq *
dt vmax``) on the pair (now, next):

* rule 8: ``cross(h0, h1) <= heading_turn_tol`` whenever either sample is in the soil;
* rule 5: ``-(unit(t1) x h1) <= push_tol`` when the next sample is in the soil;
* rule 4: ``cross(unit(t0), unit(t1)) <= turn_tol`` with ``t0`` the last in-soil
  translation (rules 4 and 5 only where the translation is faster than ``min_speed``,
  as the env's costs);
* ``stay``: when the step would take the tip out of the soil with a translation outside
  rule 3's cone about the vertical (sideways or down: the surface falls away under the
  tip, as at a trench's wall), ``z1 - H(r1) <= -(eps + margin)`` instead;
* ``out``: once the tip has been in the soil and left it with ``K_bf`` in the band (the
  dig is done), a step that would take it back in keeps it out instead,
  ``H(r1) - z1 <= eps - margin`` (a second entry is charged rules 2, 5 and 6 again;
  ``out_in_band = False`` keeps it out after any exit: measured worse on trench, where
  a tip held out short of the band left the heel in the soil to the time limit);
* ``fill``: a step that would leave the soil with K_bf short of the band's lower edge +
  ``fill_margin`` keeps the tip in (``z1 - H(r1) <= -(eps + margin)``, as ``stay``);
* rules 3 and 7 on a step that leaves the soil (optional rows, ``rules=``; off by
  default: measured, they raised the rule-4/5 cost on every terrain kind),
* ``clear``: the arm's lowest clearance point (elbow, wrists, flange; the
  env's ``clearance_names``) stays ``margin`` above the reference surface at ``q1``,
  ``-(z_k - rad_k - H(x_k, y_k)) <= -margin`` (gradient by finite differences over the
  three planar joints; the env ends an episode on clearance < 0 and on arm contact),

tightened by ``margin`` (per row), and solves the small QP

    min ||a - a_pi||^2  s.t.  g(a_pi) + G (a - a_pi) <= -margin,  -1 <= a <= 1

exactly (dual coordinate ascent over the few linearised rows, the box in closed form:
:func:`project_box_halfspaces`), re-linearised at its answer until the predicted
(nonlinear) margins hold (at most four passes).
When no action satisfies every row, rows are given up in :data:`DROP_ORDER` (rule 4
first, rule 5 last) until one does (``info["shield_feasible"] = False``); if not even
rule 5 alone can be kept, the policy's action is returned clipped. The swing joint's
column is zero in every row (the rules are planar).

:class:`RuleShield` is the env wrapper (the projection in ``step``, its time in
``shield_time_s``); :class:`Shield` is the same projection as a function of the
observation, for an agent's action path (:meth:`Shield.project`).
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np

from excav_gym.box_qp import project_box_halfspaces
from excav_gym.envs.surface import Surface
from excav_gym.plane import DigPlane
from excav_gym.rules import RULES, DigSamples

SHIELD_RULES = ("rule3", "rule4", "rule5", "rule7", "rule8", "stay", "fill", "out", "clear")
"""The rows the shield can keep: rules 3 and 7 on a step that leaves the soil, rules 4, 5
and 8 in the soil, and ``stay``: a step that would leave the soil sideways or downwards
(its translation outside rule 3's cone taken about the vertical: the surface falls away
under the tip, as over a trench's wall) keeps the tip in instead; ``out``: a tip that has
left the soil after digging is kept out (no second entry); ``clear``: the arm's clearance
points stay above the surface."""
DEFAULT_RULES = ("rule4", "rule5", "rule8", "stay", "fill", "out", "clear")
"""The rows kept by default (measured: the exit rows 3 and 7 raised the rule-4/5 cost on
every terrain kind; ``out`` took the default policy's rule-6 cost on slope from 0.055 to
0.000; ``fill``, after the depth rows' tolerance fix, 3 training seeds x 180 held-out-shape
tasks: 92.2 -> 92.8 % success, cost 0.126 -> 0.120; docs/results/issue16/out_row/;
``clear``, the same 3 seeds x 270 tasks: 6 of 810 episodes change, all on steep, held-out
92.8 -> 93.3 % success, cost 0.120 -> 0.107, training kinds unchanged;
docs/results/issue16/clear_row/)."""
DEPTH_ROWS = ("stay", "fill", "out", "clear")
"""The rows in metres (the tip's depth, the arm's clearance); the rest are in unit-vector
(cross-product) units."""
DEPTH_ROW_SCALE = 100.0
"""The depth rows are scaled by this (to cm) in the QP, so that the projection's stopping
tolerance (``Shield.tol`` = 1e-3 on the predicted margins) means 10 um on them: in metres
it was 1 mm, more than the ``out`` margin, and a tip 0.1 mm from the surface was let back in."""
DROP_ORDER = ("rule4", "stay", "fill", "rule3", "rule7", "rule8", "out", "clear")
"""Rows given up, in this order, when no action keeps them all (rule 5 is kept last)."""
CLEAR_FD = 1e-6
"""Joint step (rad) of the ``clear`` row's finite-difference gradient."""


def _depth_margin(x: dict, eps: float, ahead: bool) -> float:
    """``z_j - H(r_j) + eps`` (m) at the shallowest tip sample ``j`` of the horizon with
    ``ahead`` (else at the next one, ``j = 1``): > 0 means out of the soil there."""
    if ahead:
        return x.get("pw", x["p1"][1]) - x.get("zsw", x["zs1"]) + eps
    return x["p1"][1] - x["zs1"] + eps


class Shield:
    """The one-step projection for one (unwrapped) digging env ``u`` (see the module
    docstring); ``margins`` per rule (rule 5's in ``unit(t) . n_int`` units, rules 4 and 8
    in cross-product units).

    ``relax``: before a row is given up, loosen it by the least slack that keeps the
    others (bisection) instead of dropping it whole. Measured on the `wide` seed-0 policy,
    30 tasks each: steep 0.368 -> 0.305 cost per episode, trench 0.294 -> 0.356 (87 -> 83 %
    success), step and slope unchanged; so it is off by default. ``accumulate``: each pass
    keeps the rows of the earlier passes (no cycling between two active sets, e.g. the
    ``fill`` row and rules 4/5). Same policy and tasks: held-out 0.223 -> 0.227 cost, trench
    87 -> 83 %; off by default. The optional ``fill`` row (in ``rules``) holds the tip in
    while it would leave the soil short of the band's lower edge + ``fill_margin``. Measured
    (with and without ``accumulate``): steep 0.368 -> 0.277-0.304 cost, trench 0.294 ->
    0.325-0.365, success unchanged. The near misses it aims at (steep tasks leaving 0.01
    short of the band) stay: keeping the tip in conflicts with rule 5 there, and rule 5 is
    kept before it. That was with the depth rows' 1 mm tolerance and rule 5's 0.05 margin;
    with 10 um and 0 it pays a little (3 seeds: trench 0.259 -> 0.208 cost, held-out success
    92.2 -> 92.8 %) and is a default row since 2026-12-23. ``drop_order``: the order rows
    are given up in (:data:`DROP_ORDER`; a row not named is never given up). Measured with ``fill`` kept
    over rule 5 (order rule4, stay, rule5, rule3, rule7, rule8) on the current default
    policy, seed 0, 30 steep tasks (2026-12-20, AMD host): 17/30 successes as with the
    default shield, cost per episode 0.276 -> 5.26. The early exits became arm contacts
    and clearance failures: holding the tip in on a slope rising towards the robot drags
    the arm into it. Kept as an option for such trials, not a default.

    ``horizon``: the depth rows of ``ahead_rows`` (``stay``, ``fill``) look ``horizon``
    control steps ahead under the command held and keep the shallowest sample in (1: the
    next sample only, the default). Measured (3 training seeds, 30 trench + 30 steep tasks
    each, docs/results/issue16/shield_horizon/): success 143 -> 145 of 180 (horizon 3; only
    one seed's trench gains), trench + steep cost 0.333 -> 0.400 (rule 4 on steep); with
    ``stay`` only 144, 0.361. Not a default."""

    def __init__(self, u: Any, margins: dict[str, float] | None = None,
                 rules: tuple[str, ...] = DEFAULT_RULES, relax: bool = False,
                 accumulate: bool = False, drop_order: tuple[str, ...] = DROP_ORDER,
                 horizon: int = 1, ahead_rows: tuple[str, ...] = ("stay", "fill")) -> None:
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ValueError(f"shield horizon={horizon!r} is invalid: an integer >= 1 "
                             "(control steps the depth rows look ahead)")
        bad = [r for r in ahead_rows if r not in ("stay", "fill")]
        if bad:
            raise ValueError(f"shield ahead_rows {bad} are not supported; allowed: stay, fill")
        self.horizon, self.ahead_rows = horizon, frozenset(ahead_rows)
        for what, names in (("rules", rules), ("drop_order", drop_order)):
            bad = [r for r in names if r not in SHIELD_RULES]
            if bad:
                raise ValueError(f"shield {what} {bad} are not supported; allowed: "
                                 f"{', '.join(SHIELD_RULES)}")
        self.rules = frozenset(rules)
        self.drop_order = tuple(drop_order)
        self.u = u
        self.cfg = u.rules
        self.margins = {"rule3": 0.0, "rule4": 0.0, "rule5": 0.0, "rule7": 0.05,
                        "rule8": 0.0, "stay": 0.002, "fill": 0.002, "out": 0.0005, "clear": 0.01,
                        **(margins or {})}
        self.fill_margin = 0.02  # K_bf: "fill" holds the tip in below band lo + this
        # "clear" on the current soil (the env's own test) instead of the reference: measured
        # worse on steep (3 seeds: 63 vs 65 of 90, 0.476 vs 0.383; docs/results/issue16/clear_row/)
        self.clear_live = False
        self.passes, self.tol = 4, 1e-3
        self.relax, self.accumulate = relax, accumulate
        self.vmax = np.asarray(u.robot.vmax, dtype=float)
        self.dt = float(u.dt)
        self.eps = float(self.cfg.below_surface_eps)
        self.min_speed = float(u.cfg.min_speed) if hasattr(u, "cfg") else 1e-3
        self.last_t: tuple[float, float] | None = None
        self.dug = False  # the tip has been in the soil this episode (for ``out``)
        self.out_in_band = True  # ``out`` only once K_bf reached the band's lower edge
        self._ref, self._query = None, None
        self.stats = {"decisions": 0, "active": 0, "changed": 0, "infeasible": 0,
                      "time_s": 0.0, "max_s": 0.0}

    def reset(self) -> None:
        self.last_t = None
        self.dug = False

    def _tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """In-plane tip Jacobian ``d(r, z)/dq`` [2, 4] (the swing column is zero)."""
        poser = getattr(self.u, "poser", None)
        if poser is None:  # the public PlanarArm (slower, same numbers)
            return self.u.arm.point_rz_jacobian(q, self.u.arm.tip)[1]
        cols = [(0.0, 0.0)]
        for k in (1, 2, 3):
            qd = [0.0, 0.0, 0.0, 0.0]
            qd[k] = 1.0
            cols.append(poser.pose(q, qd).tip_velocity)
        return np.array(cols).T

    def _surface(self) -> Surface:
        ref = self.u.reference_terrain
        if self._ref is not ref:  # a new episode's terrain: the fast bilinear query on it
            self._ref, self._query = ref, Surface(np.ascontiguousarray(ref.heights),
                                                  ref.origin, ref.resolution)
        return self._query

    def predict(self, obs, a: np.ndarray) -> dict:
        """The samples now and after the command ``a``: ``q1``, tips, translations
        (``t0``: the last in-soil one, or None), headings, in-soil flags, speeds."""
        o = self.u.decode_observation(obs)
        q = np.asarray(o.q, dtype=float)
        v0 = o.tip_velocity
        in0 = o.in_soil
        fast0 = math.hypot(*v0) > self.min_speed
        t_prev = (v0 if fast0 else self.last_t) if in0 else None
        cmd = a * self.vmax
        q1 = q + self.dt * cmd
        pose = self.u.poser.pose(q1, cmd) if hasattr(self.u, "poser") else None
        if pose is None:
            p1 = self.u.pose_at(q1)
            t1 = tuple(self._tip_jacobian(q1) @ cmd)
            tip1, h1, tw, nrm = p1.tip, p1.heading, p1.tip_world, p1.normal
        else:
            tip1, h1, t1, tw = pose.tip, pose.heading, pose.tip_velocity, pose.tip_world
            nrm = pose.normal
        er = DigPlane.radial_of(nrm)
        surf = self._surface()
        zs1, slope1 = surf.height_slope(tw[0], tw[1], *er)
        # the shallowest tip sample of the horizon (the command held: p_j = p1 + (j-1) dt t1)
        zw, sw, pw, jw = zs1, slope1, tip1[1], 1
        for j in range(2, self.horizon + 1):
            s = (j - 1) * self.dt
            zj = tip1[1] + s * t1[1]
            zsj, slj = surf.height_slope(tw[0] + s * t1[0] * er[0], tw[1] + s * t1[0] * er[1],
                                         *er)
            if zsj - zj < zw - pw:
                zw, sw, pw, jw = zsj, slj, zj, j
        clear = None
        if "clear" in self.rules:
            live = getattr(self.u, "soil_surface", None) if self.clear_live else None
            clear = self._clearance(q1, cmd, surf if live is None else live,
                                    pose if pose is not None else self.u.pose_at(q1))
        return {"clear": clear,
                "q1": q1, "p0": o.tip, "p1": tip1, "t0": t_prev, "t1": t1, "h0": o.heading,
                "h1": h1, "in0": in0, "in1": zs1 - tip1[1] > self.eps, "zs1": zs1,
                "slope1": slope1, "fast1": math.hypot(*t1) > self.min_speed,
                "kbf": float(o.kbf), "lo": float(o.target[0]),
                "inw": zw - pw > self.eps, "zsw": zw, "slopew": sw, "pw": pw, "jw": jw}

    def _clearance(self, q1: np.ndarray, cmd: np.ndarray, surf: Surface, pose):
        """``(c, dc/dq)``: the arm's lowest clearance (m) above ``surf`` at ``q1`` (``pose``
        there; :meth:`~excav_gym.envs.pose.Poser.lowest_clearance`) and its gradient over
        the joints (the swing's entry zero), the gradient only within twice the row's
        margin, else None."""
        poser = self.u.poser
        c, k = poser.lowest_clearance(pose, surf.height)
        if c >= 2.0 * self.margins["clear"]:
            return c, None
        rad = poser.radii[k]
        grad = np.zeros(4)
        for j in (1, 2, 3):
            dq = np.zeros(4)
            dq[j] = CLEAR_FD
            (x, y, z) = poser.pose(q1 + dq, cmd).points_world[k]
            grad[j] = (z - rad - surf.height(x, y) - c) / CLEAR_FD
        return c, grad

    def _active(self, x: dict) -> tuple[str, ...]:
        names = self._active_rules(x)
        if x.get("clear") is not None and x["clear"][1] is not None:
            names = (*names, "clear")
        return names

    def _active_rules(self, x: dict) -> tuple[str, ...]:
        near_in = (self.dug and not x["in0"] and "out" in self.rules
                   and (not self.out_in_band or x["kbf"] >= x["lo"])
                   and x["zs1"] - x["p1"][1] > self.eps - self.margins["out"])
        if near_in and not x["in1"]:
            return ("out",)  # out, and a step that comes within the margin of going back in
        if not (x["in0"] or x["in1"]):
            return ()
        names = ["rule8"]
        if near_in:
            names.append("out")  # a second entry: keep the tip out
        exits = x["in0"] and not x["in1"]
        if exits:  # the step exits: rules 3 and 7 on the next sample
            names.append("rule7")
            if x["fast1"]:
                names.append("rule3")
        # the step, or the command held over the horizon, takes the tip out of the soil
        ahead = x["in0"] and not exits and not x.get("inw", True)  # out within the horizon
        if exits or ahead:
            if x["fast1"] and "stay" in self.rules and (exits or "stay" in self.ahead_rows):
                tr, tz = x["t1"]
                if tz < math.cos(self.cfg.exit_translation_cone) * math.hypot(tr, tz):
                    names.append("stay")
            if "fill" in self.rules and x["kbf"] < x["lo"] + self.fill_margin and \
                    (exits or "fill" in self.ahead_rows):
                names.append("fill")  # leaving short of the band: the task fails
        if x["in1"] and x["fast1"]:
            names.append("rule5")
            t0 = x["t0"]
            if t0 is not None and math.hypot(*t0) > self.min_speed:
                names.append("rule4")
        return tuple(n for n in names if n in self.rules)

    def margins_and_grads(self, x: dict, names) -> list[tuple[float, tuple, tuple]]:
        """Per active rule: ``(g, dg/dt1, dg/dh1)`` in plain floats (the same numbers as
        :meth:`reference_margins`, the rules of :data:`~excav_gym.rules.RULES`)."""
        c = self.cfg
        (h0r, h0z), (h1r, h1z) = x["h0"], x["h1"]
        out = []
        for name in names:
            if name == "rule8":
                out.append((h0r * h1z - h0z * h1r - c.heading_turn_tol, (0.0, 0.0),
                            (-h0z, h0r)))
                continue
            if name == "rule7":  # g = cos(cone) - h1_z
                out.append((math.cos(c.exit_heading_cone) - h1z, (0.0, 0.0), (0.0, -1.0)))
                continue
            if name in ("stay", "fill"):  # g = z_j - H(r_j) + eps (gradient on the tip: rows())
                out.append((_depth_margin(x, self.eps, name in self.ahead_rows), (0.0, 0.0),
                            (0.0, 0.0)))
                continue
            if name == "out":  # g = H(r1) - z1 - eps (gradient on the tip: rows())
                out.append((x["zs1"] - x["p1"][1] - self.eps, (0.0, 0.0), (0.0, 0.0)))
                continue
            if name == "clear":  # g = -clearance (gradient on the joints: rows())
                out.append((-x["clear"][0], (0.0, 0.0), (0.0, 0.0)))
                continue
            tr, tz = x["t1"]
            n = math.hypot(tr, tz)
            ur, uz = tr / n, tz / n
            if name == "rule5":  # g = -cross(u, h1) - push_tol
                g = -(ur * h1z - uz * h1r) - c.push_tol
                gu = (-h1z, h1r)
                gh = (uz, -ur)
            elif name == "rule3":  # g = cos(cone) - u . n, n the terrain normal there
                sl = x["slope1"]
                k = math.sqrt(1.0 + sl * sl)
                nr, nz = -sl / k, 1.0 / k
                g = math.cos(c.exit_translation_cone) - (ur * nr + uz * nz)
                gu = (-nr, -nz)
                gh = (0.0, 0.0)
            else:  # rule 4: g = cross(unit(t0), u) - turn_tol
                ar, az = x["t0"]
                m = math.hypot(ar, az)
                ar, az = ar / m, az / m
                g = ar * uz - az * ur - c.turn_tol
                gu = (-az, ar)
                gh = (0.0, 0.0)
            # chain through unit(): du/dt = (I - u u^T) / |t|
            d = gu[0] * ur + gu[1] * uz
            out.append((g, ((gu[0] - d * ur) / n, (gu[1] - d * uz) / n), gh))
        return out

    def reference_margins(self, x: dict, names) -> list[tuple[float, tuple, tuple]]:
        """:meth:`margins_and_grads` from :data:`excav_gym.rules.RULES` with ``jac=True``
        (the reference the fast path is tested against)."""
        t1 = np.asarray(x["t1"], dtype=float)
        t0 = np.asarray(x["t0"] if x["t0"] is not None else x["t1"], dtype=float)
        s = DigSamples(p=np.array([x["p0"], x["p1"]], dtype=float), t=np.stack([t0, t1]),
                       h=np.array([x["h0"], x["h1"]], dtype=float),
                       surface_z=np.array([x["p0"][1], x["zs1"]]),
                       surface_slope=np.array([0.0, x["slope1"]]))
        out = []
        for name in names:
            if name in ("stay", "fill"):
                out.append((_depth_margin(x, self.eps, name in self.ahead_rows), (0.0, 0.0),
                            (0.0, 0.0)))
                continue
            if name == "out":
                out.append((x["zs1"] - x["p1"][1] - self.eps, (0.0, 0.0), (0.0, 0.0)))
                continue
            if name == "clear":
                out.append((-x["clear"][0], (0.0, 0.0), (0.0, 0.0)))
                continue
            r = RULES[name](s, self.cfg, True)
            k = 1 if name == "rule5" else 0
            out.append((float(r.g[k]), tuple(r.dt[k, 1]), tuple(r.dh[k, 1])))
        return out

    def rows(self, obs, a: np.ndarray, drop: tuple[str, ...] = (),
             slack: dict[str, float] | None = None):
        """The linearised rule rows ``(G [k, 4], b [k], names)`` at the action ``a``
        (only the rules within ``margin`` of a violation; ``slack[name]`` loosens that
        rule's row by so much), and the memory update."""
        x = self.predict(obs, a)
        names = tuple(n for n in self._active(x) if n not in drop)
        if "out" in names:  # kept out, the tip is in no soil: no in-soil rows to keep
            names = tuple(n for n in names if n in ("out", "clear"))
        if not names:
            return np.zeros((0, 4)), np.zeros(0), names, x["t0"]
        mg = self.margins_and_grads(x, names)
        near = [i for i, (g, _, _) in enumerate(mg) if g > -self.margins[names[i]] - 1e-12]
        if not near:
            return np.zeros((0, 4)), np.zeros(0), names, x["t0"]
        jt = self._tip_jacobian(x["q1"]) * self.vmax  # d t1 / d a (at q1: the env's t1)
        h1r, h1z = x["h1"]
        dh1 = np.outer([-h1z, h1r], np.array([0.0, -1.0, -1.0, -1.0]) * self.vmax * self.dt)
        gs, bs = [], []
        for i in near:
            g, gt, gh = mg[i]
            if names[i] in ("stay", "fill"):  # d(r_j, z_j)/da = j dt J_tip diag(vmax)
                j, sl = ((x.get("jw", 1), x.get("slopew", x["slope1"]))
                         if names[i] in self.ahead_rows else (1, x["slope1"]))
                grad = (jt[1] - sl * jt[0]) * (j * self.dt)
            elif names[i] == "out":
                grad = (x["slope1"] * jt[0] - jt[1]) * self.dt
            elif names[i] == "clear":  # d q1 / d a = dt diag(vmax)
                grad = -x["clear"][1] * self.vmax * self.dt
            else:
                grad = np.asarray(gt) @ jt + np.asarray(gh) @ dh1
            b = (-self.margins[names[i]] - g + grad @ a
                 + (slack.get(names[i], 0.0) if slack else 0.0))
            k = DEPTH_ROW_SCALE if names[i] in DEPTH_ROWS else 1.0
            gs.append(k * grad)
            bs.append(k * b)
        return np.array(gs), np.array(bs), names, x["t0"]

    def _solve(self, obs, a: np.ndarray):
        """Sequential projection: the rows linearised at the current action, the policy's
        action ``a`` projected onto them, repeated (at most ``passes`` times) until the
        *predicted* (nonlinear) margins at the answer hold to ``tol``. When they cannot
        (no action keeps every row, or no convergence), rows are given up in
        :data:`DROP_ORDER` and it starts again; ``ok`` is True only with every row kept.
        Returns ``(action, ok, rows, t0)``; the policy's action clipped when even rule 5
        alone cannot be kept."""
        names, t_prev = (), None
        order = self.drop_order
        for k in range(len(order) + 1):
            if k and order[k - 1] not in self.rules:
                continue  # giving up a row this shield never has: the same rows again
            drop = order[:k]
            found, names, t_prev = self._sequential(obs, a, drop)
            if found is not None:
                return found, k == 0, names, t_prev
            if self.relax and k < len(order) and order[k] in self.rules:
                # before giving the rule up: its least slack
                got = self._least_slack(obs, a, drop, order[k])
                if got is not None:
                    return (*got[:1], False, *got[1:])
        return a, False, names, t_prev

    def _sequential(self, obs, a: np.ndarray, drop, slack=None):
        """``(action or None, rows, t0)``: the sequential projection of ``a`` with the rows
        of ``drop`` left out (and ``slack``), None when it fails."""
        cur, names, t_prev = a, (), None
        kept_g, kept_b = np.zeros((0, 4)), np.zeros(0)  # rows of earlier passes (accumulate)
        for _ in range(self.passes):
            g, b, names, t_prev = self.rows(obs, cur, drop, slack)
            if not len(b) or float(np.max(g @ cur - b)) <= self.tol:
                return cur, names, t_prev
            if self.accumulate:  # no cycling between two active sets
                g, b = np.vstack([kept_g, g]), np.concatenate([kept_b, b])
                kept_g, kept_b = g, b
            cur, ok = project_box_halfspaces(a, g, b)
            if not ok:
                break
        return None, names, t_prev

    def _least_slack(self, obs, a: np.ndarray, drop, name: str, top: float = 2.0,
                     halvings: int = 8):
        """The projection with ``name``'s row loosened by the least slack (bisection to
        ``top / 2**halvings``) that keeps every other row: ``(action, rows, t0)``, or None
        when even ``top`` does not."""
        best = self._sequential(obs, a, drop, {name: top})
        if best[0] is None:
            return None
        lo, hi = 0.0, top
        for _ in range(halvings):
            mid = 0.5 * (lo + hi)
            got = self._sequential(obs, a, drop, {name: mid})
            if got[0] is not None:
                hi, best = mid, got
            else:
                lo = mid
        return best

    def project(self, obs, action, new_episode: bool = False) -> np.ndarray:
        """The shielded action for observation ``obs`` and the policy's ``action``."""
        t0 = time.perf_counter()
        if new_episode:
            self.reset()
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        if self.u.decode_observation(obs).in_soil:
            self.dug = True
        out, ok, names, t_prev = self._solve(obs, a)
        self.last_t = None if t_prev is None else tuple(float(v) for v in t_prev)
        st = self.stats
        st["decisions"] += 1
        st["active"] += bool(names)
        st["changed"] += bool(np.any(np.abs(out - a) > 1e-9))
        st["infeasible"] += not ok
        dt = time.perf_counter() - t0
        st["time_s"] += dt
        st["max_s"] = max(st["max_s"], dt)
        self.last = {"shield_rows": names, "shield_feasible": ok,
                     "shield_delta": float(np.linalg.norm(out - a))}
        return out.astype(np.float32)


class RuleShield(gym.Wrapper):
    """The env with every action projected by :class:`Shield` before it is applied;
    ``info`` gains ``shield_delta`` (how far the action moved), ``shield_feasible`` and
    ``shield_rows``; ``shield_time_s`` sums the projection's wall time."""

    def __init__(self, env: gym.Env, margins: dict[str, float] | None = None,
                 rules: tuple[str, ...] = DEFAULT_RULES, horizon: int = 1) -> None:
        super().__init__(env)
        self.shield = Shield(env.unwrapped, margins, rules, horizon=horizon)
        self._obs = None
        self._first = True

    @property
    def shield_time_s(self) -> float:
        return self.shield.stats["time_s"]

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs, self._first = obs, True
        return obs, info

    def step(self, action):
        a = self.shield.project(self._obs, action, self._first)
        self._first = False
        obs, r, term, trunc, info = self.env.step(a)
        self._obs = obs
        return obs, r, term, trunc, {**info, **self.shield.last}


class ShieldedAgent:
    """An agent (``act(obs, new_episode)``) whose actions pass through a :class:`Shield` of
    ``env``: the shield's time counts in the agent's decision time."""

    def __init__(self, agent: Any, env: gym.Env, margins: dict[str, float] | None = None,
                 relax: bool = False, rules: tuple[str, ...] = DEFAULT_RULES,
                 horizon: int = 1, ahead_rows: tuple[str, ...] = ("stay", "fill")):
        self.agent = agent
        self.shield = Shield(env.unwrapped, margins, rules, relax=relax, horizon=horizon,
                             ahead_rows=ahead_rows)

    def act(self, obs, new_episode: bool = False):
        return self.shield.project(obs, self.agent.act(obs, new_episode), new_episode)

    def extra_time(self) -> float:
        f = getattr(self.agent, "extra_time", None)
        return f() if f is not None else 0.0


__all__ = ["SHIELD_RULES", "RuleShield", "Shield", "ShieldedAgent", "project_box_halfspaces"]
