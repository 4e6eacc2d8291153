"""Table II with ablations: the paper's two-stage, ``two-stage-length`` (TOPP-RA on the
minimum-length path), the pure one-stage (time objective from the paper's 2 s
trajectories) and ``one-stage-warm`` (length warm start), on the same conditions, seeds,
``K_bf`` band and dense check.

Each method runs ``starts`` single-start plans (seeds ``seed .. seed + starts - 1``, every
initial interval 2 s, the same initial trajectory for every method). A start counts as a
success when its plan passes the dense check and is the method's own result; a valid plan
that is not (a returned warm start, ``extra.fallback``) is a fallback, counted apart and
never as a success; its duration is kept in ``fallback_durations`` only.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planners.compare.conditions import Condition
from planners.reproduce.common import guarded, request

METHODS = ("two-stage", "two-stage-length", "one-stage", "one-stage-warm")
"""Table II's rows; ``two-stage`` is the paper's baseline."""


def stats(values: list[float]) -> dict[str, float | None]:
    """min / mean / population std of ``values`` (``None`` when empty)."""
    if not values:
        return {"min": None, "mean": None, "std": None}
    a = np.asarray(values, dtype=float)
    return {"min": float(a.min()), "mean": float(a.mean()), "std": float(a.std())}


def run_method(name: str, cond: Condition, kbf_width: float, starts: int, seed: int,
               cone_deg: float | None = None) -> dict[str, Any]:
    """``starts`` single-start plans of method ``name`` on ``cond``."""
    from planners.methods import get_method

    fn = get_method(name)
    runs = []
    for k in range(starts):
        req = request(cond, "time", kbf_width, cone_deg, n_starts=1, min_feasible=1,
                      dt_init=2.0, seed=seed + k)
        t = time.perf_counter()
        res, err = guarded(lambda req=req: fn(req))
        run: dict[str, Any] = {"seed": seed + k, "solve_time_s": time.perf_counter() - t}
        if res is None:
            run.update(status="failed", message=err, fallback=False)
        else:
            run.update(status=res.status, message=res.message, duration=float(res.duration),
                       kbf=float(res.kbf), fallback=bool((res.extra or {}).get("fallback", False)),
                       max_violation=float(res.max_violation) if np.isfinite(res.max_violation) else None)
        runs.append(run)
    ok = [r["status"] == "success" and not r["fallback"] for r in runs]
    fb = [r["status"] == "success" and r["fallback"] for r in runs]
    durations = [r["duration"] if o else None for r, o in zip(runs, ok, strict=True)]
    times = [d for d in durations if d is not None]
    kbfs = [r["kbf"] for r, o in zip(runs, ok, strict=True) if o]
    return {"runs": runs, "durations": durations, **stats(times),
            "successes": int(sum(ok)), "fallbacks": int(sum(fb)), "starts": starts,
            "fallback_durations": [r["duration"] for r, f in zip(runs, fb, strict=True) if f],
            "kbf_mean": float(np.mean(kbfs)) if kbfs else None,
            "solve_time_s": float(sum(r["solve_time_s"] for r in runs))}


def run_condition(cond: dict[str, Any], kbf_width: float = 0.25, starts: int = 5, seed: int = 0,
                  cone_deg: float | None = None, methods: tuple[str, ...] = METHODS) -> dict[str, Any]:
    """Every method of ``methods`` on ``cond``."""
    c = Condition(**cond)
    t0 = time.perf_counter()
    out = {m: run_method(m, c, kbf_width, starts, seed, cone_deg) for m in methods}
    return {"name": c.name, "condition": cond, "kbf_band": [c.kbf, c.kbf + kbf_width],
            "cone_deg": cone_deg, "methods": out, "wall_time_s": time.perf_counter() - t0}
