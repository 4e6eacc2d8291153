"""The paper's one-stage planner: waypoints and time intervals optimised together (SLSQP).

``plan(request)`` builds the optimizer's :class:`~planners.problem.Setting`, draws seeded
stochastic initial trajectories with IK, runs SLSQP (:func:`planners.problem.solve.optimise`,
exact Jacobians of :class:`~planners.problem.Problem`) on each -- feasibility first, then
the objective from there -- re-checks every result on the dense uniform resampling
(:func:`~planners.problem.dense_check`), re-solves with samples added where that check
failed (:func:`refine`), and returns the best feasible plan.
``plan_warm`` (method ``one-stage-warm``) puts the objective's warm start (minimum length,
then a uniform time rescaling) in front of the time objective; a start that returns that
warm start is reported as a fallback (``extra.fallback``), not as the objective's optimum.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from planners.initial import initial_guess
from planners.objectives import OBJECTIVES
from planners.problem import (
    DenseCheck,
    Layout,
    Problem,
    Setting,
    check_setting,
    dense_check,
    make_setting,
    no_trajectory,
    result_from,
)
from planners.problem.constraints import RULE_TOL, TOLERANCES
from planners.problem.refine import REFINE_ROUNDS, violating_fractions
from planners.problem.samples import dense_times
from planners.problem.solve import optimise
from planners.request import PlanRequest
from planners.result import PlanResult
from planners.trajectory import spline_sampler

METHOD = "one-stage"
WARM_METHOD = "one-stage-warm"
"""The time objective warm-started by the length objective and a time rescaling."""


@dataclasses.dataclass
class Attempt:
    """One start: the decision vector, its objective value, and its dense check."""

    x: np.ndarray
    objective: float
    iterations: int
    optimizer_ok: bool
    check: DenseCheck
    message: str
    fallback: bool = False
    """The result is the warm start, not this objective's own solve (``one-stage-warm``)."""
    retimed: float | None = None
    """Factor by which :func:`retime_to_limits` stretched every interval (``None``: not)."""
    second_box: str | None = None
    """The trust region of a second solve after the objective's own failed the dense check."""


PAPER_DT_INIT = 2.0
"""The paper's initial trajectories: every interval 2 s (s); the time objective's start
(unless the request sets ``dt_init``; ``one-stage-warm`` keeps the automatic intervals)."""


def attempt_ipopt(req: PlanRequest, setting: Setting, x0: np.ndarray) -> Attempt:
    """One IPOPT solve of the request's own objective from ``x0`` (no feasibility phase, no
    warm start, no time rescaling), the dense check, and one re-solve on twice the samples
    when the optimizer's samples passed but the dense check did not."""
    from planners.casadi_nlp import nlp_for
    from planners.problem.solve import variable_bounds

    layout = Layout(req.n_segments)
    checker = check_setting(setting, req)
    fixed = req.finish_time is not None
    bounds = variable_bounds(setting, layout, req)
    per_segment, x, it, ok, msg = req.per_segment, x0, 0, False, ""
    for per_segment in (req.per_segment, 2 * req.per_segment):
        nlp = nlp_for(setting, layout.n, per_segment, req.objective, fixed, max_iter=req.max_iter)
        x, it_k, ok, msg = nlp.solve(setting, x, bounds, req.finish_time)
        it += it_k
        chk = _check_x(checker, req, layout, x)
        if chk.ok or not ok:
            break
    f = OBJECTIVES[req.objective](Problem(layout, setting, req.per_segment).evaluate(x))[0]
    return Attempt(x, f, it, ok, chk, msg)


def attempt(req: PlanRequest, setting: Setting, x0: np.ndarray, warm: bool = False,
            **kw) -> Attempt:
    """One SLSQP optimisation from ``x0`` followed by the dense check (and :func:`refine`
    where the optimizer's samples passed but the dense check did not).

    ``warm``: first solve the objective's ``warm_start`` objective (length, for time) and,
    for a free duration, rescale time (method ``one-stage-warm``); when the objective's own
    solve then fails the dense check, the (feasible) warm start is returned with
    ``fallback=True``. Without ``warm`` the objective is solved from ``x0`` itself.
    """
    layout = Layout(req.n_segments)
    checker = check_setting(setting, req)
    # feasibility first (a few iterations), then the objective from that feasible point
    feas_kw = {k: v for k, v in kw.items() if k != "box"}  # restart boxes: a few iterations
    xf, it0, _, _ = optimise(req, setting, layout, x0, req.per_segment, objective="none", **feas_kw)
    name = req.objective if kw.get("objective") is None else kw["objective"]
    spec = OBJECTIVES[name]
    free_time = req.finish_time is None and not kw.get("fixed_dt")
    warm_start = spec.warm_start if warm else None
    if warm_start is not None:
        wkw = {**kw, "objective": warm_start}
        xw, itw, okw, _ = optimise(req, setting, layout, xf, req.per_segment, trust=False, **wkw)
        it0 += itw
        if okw and _violation_of(setting, layout, req, xw) <= 1e-6:
            xf = xw
        if spec.rescale_time and free_time:
            xf = rescale_time(setting, layout, xf, req)
    # plain SLSQP is fast when it converges; if it leaves the feasible set, redo the
    # objective phase inside the trust region from the same feasible point
    plain = not spec.trust_region
    x, it, ok, msg = optimise(req, setting, layout, xf, req.per_segment, trust=not plain, **kw)
    it += it0
    chk = _check_x(checker, req, layout, x)
    retimed = None
    if not chk.ok and free_time and only_rates_fail(chk):
        x, chk, retimed = _retimed_if_it_passes(checker, req, layout, x, chk)
    if plain and not (ok and chk.ok):
        x2, it2, ok2, msg2 = optimise(req, setting, layout, xf, req.per_segment, **kw)
        it += it2
        chk2 = _check_x(checker, req, layout, x2)
        if chk2.ok or not chk.ok:
            x, ok, msg, chk = x2, ok2, msg2, chk2
    if not chk.ok and ok:
        # the optimizer's samples passed but the dense check did not: refine the sampling
        x, it2, ok, chk, msg = refine(req, setting, layout, x, chk, msg, **kw)
        it += it2
    if not chk.ok and setting.weighted_rules:
        # the weighted rows let the direction turn where the tip is almost still: go on
        # from there with the rules' own rows
        unit = dataclasses.replace(setting, weighted_rules=False)
        x2, it2, ok2, msg2 = optimise(req, unit, layout, x, req.per_segment, **kw)
        it += it2
        chk2 = _check_x(checker, req, layout, x2)
        if not chk2.ok and ok2:
            x2, it3, ok2, chk2, msg2 = refine(req, unit, layout, x2, chk2, msg2, **kw)
            it += it3
        if chk2.ok or chk2.max_violation < chk.max_violation:
            x, ok, chk, msg = x2, ok2, chk2, msg2 + "; re-solved with the rules' own rows"
    if not chk.ok and free_time and only_rates_fail(chk):
        x, chk, retimed = _retimed_if_it_passes(checker, req, layout, x, chk)
    fallback = False
    if not chk.ok and warm_start is not None:
        # fall back on the warm start (already feasible, time-rescaled): a valid plan, but
        # not this objective's optimum -- flagged, and never counted as the method's success
        chk_w = _check_x(checker, req, layout, xf)
        if chk_w.ok:
            x, chk, fallback = xf, chk_w, True
            msg = f"{msg}; returned the {warm_start}-objective warm start"
    f = OBJECTIVES[req.objective](Problem(layout, setting, req.per_segment).evaluate(x))[0]
    if retimed is not None:
        msg += f"; retimed x{retimed:.4f} to the dense joint-rate limits"
    out = Attempt(x, f, it, ok, chk, msg, fallback, retimed)
    if not chk.ok and (kw.get("box") or spec.box) == "moving":
        # the moving box's result fails the dense check after every repair: solve again from
        # the same start with a fresh SLSQP call per box (a second local solver, recorded)
        again = attempt(req, setting, x0, warm=warm, **{**kw, "box": "restart"})
        again.iterations += out.iterations
        again.second_box = "restart"
        if again.check.ok or again.check.max_violation < chk.max_violation:
            again.message += "; re-solved with the restart-box trust region"
            return again
        out.iterations = again.iterations
    return out


def _retimed_if_it_passes(checker: Setting, req: PlanRequest, layout: Layout, x: np.ndarray,
                          chk: DenseCheck) -> tuple[np.ndarray, DenseCheck, float | None]:
    """:func:`retime_to_limits` where that passes the dense check, else ``x`` unchanged."""
    x2, chk2, s = retime_to_limits(checker, req, layout, x)
    return (x2, chk2, s) if chk2.ok else (x, chk, None)


RATE_CONSTRAINTS = ("velocity", "acceleration")
"""The dense-check constraints a uniform time scaling can repair."""


def only_rates_fail(chk: DenseCheck) -> bool:
    """Whether every failing constraint of ``chk`` is a joint-rate limit."""
    bad = [k for k, v in chk.violations.items() if v > TOLERANCES.get(k, RULE_TOL)]
    return bool(bad) and all(k in RATE_CONSTRAINTS for k in bad)


def retime_to_limits(checker: Setting, req: PlanRequest, layout: Layout, x: np.ndarray,
                     ) -> tuple[np.ndarray, DenseCheck, float]:
    """Stretch every interval by the one factor that brings the dense samples' joint
    velocities and accelerations within the limits of ``checker`` (the margin-free check
    setting): the path, and with it every rule, K_bf and clearance, is unchanged;
    velocities scale by ``1/s``, accelerations by ``1/s^2``. Returns the retimed ``x``,
    its dense check and ``s`` (> 1). The time objective's optimum saturates the limits at
    its samples, so between them a spline can exceed them by a little."""
    q, dt = layout.split(x)
    _, sampler = spline_sampler(checker.swing, req.robot, q, dt)
    _, qd, qdd = sampler(dense_times(float(np.sum(dt))))
    rv = float(np.max(np.abs(qd[:, 1:4]))) / checker.vmax
    ra = float(np.max(np.abs(qdd[:, 1:4]))) / checker.amax
    s = max(1.0, rv, float(np.sqrt(ra))) * (1.0 + 1e-6)
    x2 = layout.join(q, np.minimum(dt * s, req.dt_bounds[1]))  # s > 1: only the upper bound
    return x2, _check_x(checker, req, layout, x2), s


def refine(req: PlanRequest, setting: Setting, layout: Layout, x: np.ndarray, chk: DenseCheck,
           msg: str, **kw) -> tuple[np.ndarray, int, bool, DenseCheck, str]:
    """Re-solve with the dense check's failing samples added to the optimizer's
    (:func:`~planners.problem.refine.violating_fractions`), each round from the last
    round's result, up to :data:`REFINE_ROUNDS` times; where no failure has a place on the
    path (an end rule), once with twice the samples per segment. Where the dense check's
    K_bf fails, the next round shifts the optimizer's K_bf by the difference between the
    two (``Setting.kbf_bias``). A round that returns its own start ends the refinement.
    Returns the best result (passing, else least violating) as
    ``(x, iterations, optimizer_ok, check, message)``.
    """
    checker = check_setting(setting, req)
    seg, tau = np.zeros(0, dtype=int), np.zeros(0)
    it, ok, best = 0, True, (x, True, chk, msg)
    for _ in range(REFINE_ROUNDS):
        x_start = x
        q, dt = layout.split(x)
        _, sampler = spline_sampler(setting.swing, req.robot, q, dt)
        s_new, t_new = violating_fractions(checker, sampler, dt)
        biased = chk.violations["kbf"] > TOLERANCES["kbf"]
        if biased:
            # K_bf is an integral over the path: where the optimizer's samples misjudge it,
            # shift its band by the dense check's difference (no place to add samples)
            extra = (seg, tau) if seg.size else None
            k_opt = Problem(layout, setting, req.per_segment, extra=extra).evaluate(x).fill_factor[0]
            setting = dataclasses.replace(setting, kbf_bias=chk.kbf - k_opt)
        doubled = s_new.size == 0 and not biased
        if s_new.size == 0 and seg.size and not biased:
            break  # the located failures are gone; what is left has no place on the path
        if biased and s_new.size == 0:
            x, it2, ok, msg = optimise(req, setting, layout, x, req.per_segment,
                                       extra=(seg, tau) if seg.size else None, **kw)
            msg += f"; refined: K_bf bias {setting.kbf_bias:+.4f}"
        elif doubled:
            x, it2, ok, msg = optimise(req, setting, layout, x, 2 * req.per_segment, **kw)
            msg += "; refined: twice the samples"
        else:
            seg, tau = np.concatenate([seg, s_new]), np.concatenate([tau, t_new])
            x, it2, ok, msg = optimise(req, setting, layout, x, req.per_segment,
                                       extra=(seg, tau), **kw)
            msg += f"; refined: {seg.size} samples added where the dense check failed"
        it += it2
        chk = _check_x(checker, req, layout, x)
        if chk.ok or chk.max_violation < best[2].max_violation:
            best = (x, ok, chk, msg)
        if chk.ok or not ok or doubled:
            break
        if np.array_equal(x, x_start):
            # the round returned its own start: the next would add the same failing samples
            # again to the same point (measured: 79 iterations each for nothing, twice)
            break
    x, ok, chk, msg = best
    return x, it, ok, chk, msg


def _violation_of(setting: Setting, layout: Layout, req: PlanRequest, x: np.ndarray) -> float:
    """Largest violation of the optimizer's own inequality constraints at ``x``."""
    return max(0.0, -float(np.min(Problem(layout, setting, req.per_segment).inequalities(x)[0])))


def rescale_time(setting: Setting, layout: Layout, x: np.ndarray, req: PlanRequest) -> np.ndarray:
    """Scale every interval by the same factor so the fastest sample just meets its limit.

    Scaling time leaves the path (and so every rule, K_bf and clearance) unchanged;
    velocities scale by 1/s and accelerations by 1/s^2. A warm start for minimum time.
    """
    prob = Problem(layout, setting, req.per_segment)
    ev = prob.evaluate(x)
    v = np.abs(ev.w.vel @ ev.Q).max() / (setting.vmax * setting.limit_margin)
    a = np.abs(ev.w.acc @ ev.Q).max() / (setting.amax * setting.limit_margin)
    scale = max(v, np.sqrt(a), 1e-6) * 1.02
    q, dt = layout.split(x)
    lo, hi = req.dt_bounds
    return layout.join(q, np.clip(dt * scale, lo, hi))


def _check_x(setting: Setting, req: PlanRequest, layout: Layout, x: np.ndarray) -> DenseCheck:
    """The dense check of decision vector ``x`` (``setting``: the check's setting)."""
    q, dt = layout.split(x)
    spline, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    return dense_check(setting, sampler, spline.duration)[0]


def infeasible_message(attempts: list[Attempt], errors: list[str], kbf=None) -> str:
    """Name the constraint that could not be met (from the closest attempt)."""
    if not attempts:
        return (
            f"constraint 'kbf' could not be met: no initial scoop reaches K_bf={kbf} "
            f"within the joint limits ({errors[-1] if errors else 'unknown'})"
        )
    best = min(attempts, key=lambda a: a.check.max_violation)
    name, v = best.check.worst()
    return (
        f"no feasible plan in {len(attempts)} starts: constraint {name!r} could not be met "
        f"(closest attempt violates it by {v:.3g})"
    )


def plan(req: PlanRequest, warm: bool = False) -> PlanResult:
    """Plan with the one-stage method (multi-start; best feasible result wins).

    The time objective starts from the paper's initial trajectories (every interval
    :data:`PAPER_DT_INIT` unless ``req.dt_init`` is set) and optimises waypoints and
    intervals together, with no length stage. ``warm`` (method ``one-stage-warm``, SLSQP
    only): warm-start it with the length objective and a time rescaling, from automatic
    intervals; a start that returns that warm start is a fallback (``extra.fallback``).
    """
    t0 = time.perf_counter()
    method = WARM_METHOD if warm else METHOD
    ipopt = req.solver == "ipopt"
    if warm and ipopt:
        raise ValueError(f"method {WARM_METHOD!r} has no ipopt backend; use --solver slsqp")
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    rng = np.random.default_rng(req.seed)
    attempts: list[Attempt] = []
    errors: list[str] = []
    dt_init = req.dt_init
    if not warm and dt_init is None and req.objective == "time":
        dt_init = PAPER_DT_INIT
    for _ in range(req.n_starts):
        try:
            x0 = initial_guess(setting, layout, rng, dt_init)
        except ValueError as err:
            errors.append(str(err))
            continue
        box = {} if req.box is None else {"box": req.box}
        attempts.append(attempt_ipopt(req, setting, x0) if ipopt
                        else attempt(req, setting, x0, warm=warm, **box))
        if sum(a.check.ok for a in attempts) >= req.min_feasible:
            break
    total_it = sum(a.iterations for a in attempts)
    feasible = [a for a in attempts if a.check.ok]
    elapsed = time.perf_counter() - t0
    extra = {"starts": len(attempts), "feasible_starts": len(feasible), "solver": req.solver,
             "box": None if ipopt else (req.box or OBJECTIVES[req.objective].box),
             "dt_init": dt_init, "warm_start": OBJECTIVES[req.objective].warm_start if warm else None,
             "fallback_starts": sum(a.fallback for a in attempts), "fallback": False,
             "retimed_starts": sum(a.retimed is not None for a in attempts),
             "second_box_starts": sum(a.second_box is not None for a in attempts)}
    if ipopt:
        extra["unconverged_starts"] = sum(not a.optimizer_ok for a in attempts)
    if feasible:
        best = min(feasible, key=lambda a: a.objective)
        status, msg = "success", f"feasible plan found ({len(feasible)}/{len(attempts)} starts)"
        extra["retimed"] = best.retimed
        extra["second_box"] = best.second_box
        if best.second_box is not None:
            msg += (f"; solved again with the {best.second_box}-box trust region (the moving "
                    "box's plan failed the dense check)")
        if best.retimed is not None:
            msg += (f"; its intervals were stretched x{best.retimed:.4f} to meet the dense "
                    "joint-rate limits")
        if best.fallback:
            extra["fallback"] = True
            msg += (f"; fallback: the plan is the {extra['warm_start']}-objective warm start, "
                    f"not a {req.objective}-objective optimum ({best.message})")
    else:
        best = min(attempts, key=lambda a: a.check.max_violation) if attempts else None
        status, msg = "infeasible", infeasible_message(attempts, errors, req.kbf)
    if best is None:
        return no_trajectory(req, method, status, msg, elapsed, extra)
    q, dt = layout.split(best.x)
    spline, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    return result_from(req, setting, method, status, msg, sampler, spline.duration,
                       spline.knots, q, elapsed, total_it, extra)


def plan_warm(req: PlanRequest) -> PlanResult:
    """Method ``one-stage-warm``: :func:`plan` with the length warm start (SLSQP)."""
    return plan(req, warm=True)
