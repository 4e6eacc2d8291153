"""Running the comparison: both methods on each condition, in worker processes (this
machine's process pool, or Ray actors with ``backend="ray"``: :mod:`excav_gym.parallel`).

Every condition's JSON (and the best plan of each method) is written as soon as it
finishes, so ``--resume`` can reuse it; the table's JSON, Markdown and figure follow.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from planners.compare.aggregate import summarise
from planners.compare.conditions import (
    BASELINE,
    CONDITIONS,
    OBJECTIVE,
    CompareConfig,
    Condition,
    load_paper_tables,
    paper_values,
)
from planners.compare.figures import draw_figure
from planners.compare.markdown import markdown, write_markdown_atomic
from planners.methods import get_method
from planners.request import PlanRequest
from planners.result import PlanResult, write_json_atomic
from planners.threads import solver_threads


def _request(cfg: CompareConfig, cond: Condition, **kw: Any) -> PlanRequest:
    """The paper's request for ``cond`` under ``cfg`` (``kw``: per-run overrides)."""
    extra = {} if cfg.max_iter is None else {"max_iter": cfg.max_iter}
    return PlanRequest.from_spec(
        cond.terrain, start_x=cond.x, kbf=(cond.kbf, cond.kbf + cfg.kbf_width),
        objective=OBJECTIVE[cfg.table], vmax=cfg.vmax, **extra, **kw,
    )


def _run(fn: Callable[[], PlanResult]) -> tuple[PlanResult | None, str | None]:
    try:
        return fn(), None
    except Exception as err:  # a crashing method is a failed run, not a crashed comparison
        frame = traceback.extract_tb(err.__traceback__)[-1]
        where = f"{Path(frame.filename).name}:{frame.lineno}"
        return None, f"crashed: {type(err).__name__}: {err} (at {where})"


def _summary(res: PlanResult | None, error: str | None, seed: int | None = None) -> dict[str, Any]:
    if res is None:
        out = {"status": "failed", "message": error or "no result"}
    else:
        out = {
            "status": res.status, "message": res.message,
            "joint_length": float(res.joint_length), "duration": float(res.duration),
            "kbf": float(res.kbf), "solve_time_s": float(res.solve_time_s),
            "max_violation": None if not np.isfinite(res.max_violation) else float(res.max_violation),
        }
        if res.extra:
            out["extra"] = _jsonable(res.extra)
        out["fallback"] = bool(res.extra.get("fallback", False))
    if seed is not None:
        out["seed"] = seed
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def is_success(run: dict[str, Any]) -> bool:
    """A run counts as its method's success: a plan passing the dense check that is the
    method's own result (a fallback is counted apart, never as a success)."""
    return run["status"] == "success" and not run.get("fallback", False)


def is_fallback(run: dict[str, Any]) -> bool:
    """A valid plan that is not the method's own result (``extra.fallback``)."""
    return run["status"] == "success" and bool(run.get("fallback", False))


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"min": None, "mean": None, "std": None}
    a = np.asarray(values, dtype=float)
    return {"min": float(a.min()), "mean": float(a.mean()), "std": float(a.std())}


def run_condition(cfg_dict: dict[str, Any], cond_dict: dict[str, Any], out_dir: str) -> dict[str, Any]:
    """Run both methods on one condition and write its JSON (and best plans) atomically."""
    with solver_threads():  # one BLAS thread per solving process (EXCAV_SOLVER_THREADS)
        return _run_condition(CompareConfig(**cfg_dict), Condition(**cond_dict), out_dir)


def _run_condition(cfg: CompareConfig, cond: Condition, out_dir: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    folder = Path(out_dir) / f"table{cfg.table}"
    plans = folder / "plans" / cond.name
    methods: dict[str, Any] = {}
    best: dict[str, PlanResult] = {}
    if cfg.table == 1:
        from planners.baselines.three_phase import GRIDS

        grid = GRIDS[cfg.three_phase_grid]
        req = _request(cfg, cond)
        res, err = _run(lambda: get_method("three-phase")(req, grid=grid))
        s = _summary(res, err)
        s.update(successes=int(is_success(s)), fallbacks=int(is_fallback(s)),
                 success_rate=float(is_success(s)))
        methods["three-phase"] = s
        if res is not None and res.success:
            best["three-phase"] = res
        req = _request(cfg, cond, n_starts=cfg.starts, min_feasible=cfg.starts, seed=cfg.seed)
        res, err = _run(lambda: get_method("one-stage")(req))
        s = _summary(res, err)
        ex = (res.extra if res is not None else {}) or {}
        n, k = ex.get("starts", cfg.starts), ex.get("feasible_starts", int(res is not None and res.success))
        f = int(ex.get("fallback_starts", 0))
        s.update(successes=int(k) - f, fallbacks=f, success_rate=float(int(k) - f) / max(int(n), 1))
        methods["one-stage"] = s
        if res is not None and res.success:
            best["one-stage"] = res
        for m in methods.values():
            m["value"] = m.get("joint_length") if is_success(m) else None
    else:
        fns = {name: get_method(name) for name in (BASELINE[2], "one-stage")}
        for name, fn in fns.items():
            runs = []
            for k in range(cfg.starts):
                seed = cfg.seed + k
                req = _request(cfg, cond, n_starts=1, min_feasible=1, dt_init=2.0, seed=seed)
                res, err = _run(lambda fn=fn, req=req: fn(req))
                run = _summary(res, err, seed)
                runs.append(run)
                if is_success(run) and (name not in best or res.duration < best[name].duration):
                    best[name] = res
            durations = [r["duration"] if is_success(r) else None for r in runs]
            times = [d for d in durations if d is not None]
            methods[name] = {
                "runs": runs, **_stats(times), "durations": durations,
                "n_success": len(times), "successes": len(times),
                "fallbacks": sum(is_fallback(r) for r in runs),
                "success_rate": len(times) / cfg.starts,
                "solve_time_s": float(sum(r.get("solve_time_s", 0.0) for r in runs)),
            }
    plan_files = {}
    for name, res in best.items():
        path = plans / f"{name}.json"
        res.write_json(path)
        plan_files[name] = str(path.relative_to(out_dir))
    out = {
        "table": cfg.table, "condition": dataclasses.asdict(cond), "name": cond.name,
        "config": cfg.to_dict(), "methods": methods, "plans": plan_files,
        "paper": paper_values(load_paper_tables(), cfg.table, cond),
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json_atomic(out, folder / f"{cond.name}.json")
    return out


def _cached(out_dir: Path, cfg: CompareConfig, cond: Condition) -> dict[str, Any] | None:
    f = out_dir / f"table{cfg.table}" / f"{cond.name}.json"
    try:
        d = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    return d if d.get("config") == cfg.to_dict() else None


def compare(
    cfg: CompareConfig,
    out_dir: str | os.PathLike[str] = "results/compare",
    conditions: list[Condition] | None = None,
    workers: int = 2,
    figure: Condition | None = None,
    resume: bool = False,
    progress: bool = True,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """Run the comparison; returns the table's JSON (also written to ``out_dir``).
    ``backend``/``address``: where the conditions run (:func:`excav_gym.parallel.open_pool`;
    the workers write their files under ``out_dir``, so a cluster needs a shared one)."""
    from tqdm import tqdm

    from excav_gym.parallel import check_backend, open_pool

    check_backend(backend, address)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    conds = list(conditions or CONDITIONS)
    done: dict[str, dict[str, Any]] = {}
    todo = []
    for c in conds:
        hit = _cached(out, cfg, c) if resume else None
        if hit is not None:
            done[c.name] = hit
        else:
            todo.append(c)
    bar = tqdm(total=len(conds), initial=len(done), desc=f"table {cfg.table}", unit="cond",
               disable=not progress)
    t0 = time.perf_counter()
    # absolute: a Ray worker's working directory is not this one
    run = functools.partial(run_condition, cfg.to_dict(), out_dir=str(out.resolve()))
    if todo:
        # one condition on the process pool: in this process (Ray runs where it was asked to)
        n = 1 if backend == "process" and len(todo) <= 1 else workers
        with open_pool(backend, n, run, address=address) as pool:
            for i, res in pool.imap([dataclasses.asdict(c) for c in todo]):
                done[todo[i].name] = res
                bar.set_postfix_str(todo[i].name)
                bar.update()
    bar.close()
    results = [done[c.name] for c in conds]
    summary = summarise(cfg.table, results)
    data = {"table": cfg.table, "config": cfg.to_dict(), "wall_time_s": time.perf_counter() - t0,
            "conditions": results, "summary": summary}
    write_json_atomic(data, out / f"table{cfg.table}.json")
    write_markdown_atomic(markdown(cfg.table, cfg, results, summary), out / f"table{cfg.table}.md")
    fig_cond = figure or next((c for c in conds if c.name == "x0.8_z0_k3"), conds[0])
    if fig_cond in conds:
        png = draw_figure(out, cfg.table, fig_cond)
        data["figure"] = str(png) if png else None
    return data
