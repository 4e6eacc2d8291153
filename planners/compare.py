"""Reproduce the paper's Tables I and II: the one-stage method against its baselines.

``python -m planners compare --table 1|2 [--starts N] [--workers W] [--out DIR]
[--figure CONDITION]`` runs the paper's 12 conditions -- entry points ``(x, z)`` =
(0.6, 0), (0.8, 0), (0.6, -0.1), (0.8, -0.1) m on flat terrain at height ``z``, times
``K_bf`` = 1, 2, 3 (requested as the range ``(K, K + kbf_width)``):

* Table I: the minimal joint-trajectory length of the three-phase grid search against
  the one-stage method with the length objective (best of ``starts`` initial
  trajectories);
* Table II: min, mean and standard deviation of the total time over ``starts`` initial
  trajectories (all initial intervals 2 s, seeds ``seed .. seed + starts - 1``, the same
  initial trajectory for both methods), two-stage against one-stage, time objective;

and the success rate of every method. Every plan is judged by the same dense check
(:mod:`planners.check`). Outputs under ``DIR`` (all written atomically)::

    tableN/<condition>.json          one per condition, written as soon as it finishes
    tableN/plans/<condition>/<method>.json   the best plan of each method (DESIGN JSON)
    tableN.json, tableN.md           all conditions, the paper's values beside ours
    tableN_<condition>.png           joint trajectories and bucket paths, both methods

A rerun with ``--resume`` reuses the condition files of an identical configuration.
Aggregates follow the paper: the mean over conditions of the per-condition ratio
(one-stage / baseline); standard deviations are population values (``ddof=0``) over
the successful starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from planners.result import PlanResult, write_json_atomic

POSITIONS: tuple[tuple[float, float], ...] = ((0.6, 0.0), (0.8, 0.0), (0.6, -0.1), (0.8, -0.1))
"""The paper's entry points ``(x, z)`` (m), in the order of its tables' columns."""
KBFS: tuple[float, ...] = (1.0, 2.0, 3.0)
"""The paper's desired fill factors, in the order of its tables' rows."""

BASELINE = {1: "three-phase", 2: "two-stage"}
OBJECTIVE = {1: "length", 2: "time"}
METRIC = {1: "joint_length", 2: "duration"}

TARGETS = {
    1: {"length_ratio": 0.45},
    2: {"mean_ratio": 0.82, "min_ratio": 0.84, "std_ratio": 1.0},
}
"""Targets the brief asks to report against (ratios one-stage / baseline, at most)."""


@dataclass(frozen=True)
class Condition:
    x: float
    z: float
    kbf: float

    @property
    def name(self) -> str:
        return f"x{self.x:g}_z{self.z:g}_k{self.kbf:g}"

    @property
    def terrain(self) -> str:
        return f"flat:{self.z:g}"

    @property
    def row(self) -> int:
        return KBFS.index(self.kbf)

    @property
    def col(self) -> int:
        return POSITIONS.index((self.x, self.z))


CONDITIONS: tuple[Condition, ...] = tuple(Condition(x, z, k) for k in KBFS for x, z in POSITIONS)
"""The 12 conditions, row-major as in the paper's tables."""


def parse_condition(text: str) -> Condition:
    """``x0.8_z0_k3`` or ``0.8,0,3`` -> the matching paper condition (``ValueError`` if none)."""
    t = text.strip()
    for c in CONDITIONS:
        if t == c.name:
            return c
    try:
        x, z, k = (float(v) for v in t.split(","))
    except ValueError:
        raise ValueError(
            f"condition {text!r} is invalid: expected NAME (e.g. x0.8_z0_k3) or X,Z,K; "
            f"allowed names: {', '.join(c.name for c in CONDITIONS)}"
        ) from None
    for c in CONDITIONS:
        if math.isclose(c.x, x) and math.isclose(c.z, z) and math.isclose(c.kbf, k):
            return c
    raise ValueError(f"condition {text!r} is not one of the paper's: "
                     f"{', '.join(c.name for c in CONDITIONS)}")


@dataclass(frozen=True)
class CompareConfig:
    """One comparison run (saved with its results; ``--resume`` matches on it)."""

    table: int
    starts: int = 5
    seed: int = 0
    kbf_width: float = 0.25
    vmax: float | None = None
    three_phase_grid: str = "default"
    max_iter: int | None = None

    def __post_init__(self) -> None:
        if self.table not in (1, 2):
            raise ValueError(f"table={self.table} is invalid; allowed: 1, 2")
        if self.starts < 1:
            raise ValueError(f"starts={self.starts} is invalid: it must be >= 1")
        if not self.kbf_width >= 0:
            raise ValueError(f"kbf_width={self.kbf_width} is invalid: it must be >= 0")
        from planners.baselines.three_phase import GRIDS

        if self.three_phase_grid not in GRIDS:
            raise ValueError(f"three_phase_grid={self.three_phase_grid!r} is unknown; "
                             f"allowed: {', '.join(GRIDS)}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def load_paper_tables() -> dict[str, Any]:
    """The paper's Tables I and II (``planners/data/paper_tables.json``)."""
    text = resources.files("planners").joinpath("data/paper_tables.json").read_text()
    return json.loads(text)


def paper_values(paper: dict[str, Any], table: int, cond: Condition) -> dict[str, Any]:
    """The paper's numbers for one condition, keyed by method."""
    r, c = cond.row, cond.col
    if table == 1:
        t = paper["table1"]
        return {m: t[m][r][c] for m in ("three-phase", "one-stage")}
    t = paper["table2"]
    return {m: {k: t[m][k][r][c] for k in ("min", "mean", "std")} for m in ("two-stage", "one-stage")}


# ----------------------------------------------------------------------------- one condition


def _request(cfg: CompareConfig, cond: Condition, **kw):
    from planners.request import PlanRequest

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


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"min": None, "mean": None, "std": None}
    a = np.asarray(values, dtype=float)
    return {"min": float(a.min()), "mean": float(a.mean()), "std": float(a.std())}


def run_condition(cfg_dict: dict[str, Any], cond_dict: dict[str, Any], out_dir: str) -> dict[str, Any]:
    """Run both methods on one condition and write its JSON (and best plans) atomically."""
    cfg = CompareConfig(**cfg_dict)
    cond = Condition(**cond_dict)
    t0 = time.perf_counter()
    folder = Path(out_dir) / f"table{cfg.table}"
    plans = folder / "plans" / cond.name
    methods: dict[str, Any] = {}
    best: dict[str, PlanResult] = {}
    if cfg.table == 1:
        from planners import one_stage
        from planners.baselines import three_phase

        grid = three_phase.GRIDS[cfg.three_phase_grid]
        req = _request(cfg, cond)
        res, err = _run(lambda: three_phase.plan(req, grid))
        methods["three-phase"] = _summary(res, err)
        methods["three-phase"]["success_rate"] = float(res is not None and res.success)
        if res is not None and res.success:
            best["three-phase"] = res
        req = _request(cfg, cond, n_starts=cfg.starts, min_feasible=cfg.starts, seed=cfg.seed)
        res, err = _run(lambda: one_stage.plan(req))
        s = _summary(res, err)
        ex = (res.extra if res is not None else {}) or {}
        n, k = ex.get("starts", cfg.starts), ex.get("feasible_starts", int(res is not None and res.success))
        s["success_rate"] = float(k) / max(int(n), 1)
        methods["one-stage"] = s
        if res is not None and res.success:
            best["one-stage"] = res
        for m in methods.values():
            m["value"] = m.get("joint_length") if m["status"] == "success" else None
    else:
        from planners import one_stage
        from planners.baselines import two_stage

        fns = {"two-stage": two_stage.plan, "one-stage": one_stage.plan}
        for name, fn in fns.items():
            runs = []
            for k in range(cfg.starts):
                seed = cfg.seed + k
                req = _request(cfg, cond, n_starts=1, min_feasible=1, dt_init=2.0, seed=seed)
                res, err = _run(lambda fn=fn, req=req: fn(req))
                runs.append(_summary(res, err, seed))
                if res is not None and res.success and (
                    name not in best or res.duration < best[name].duration
                ):
                    best[name] = res
            times = [r["duration"] for r in runs if r["status"] == "success"]
            methods[name] = {
                "runs": runs, **_stats(times), "n_success": len(times),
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


# ----------------------------------------------------------------------------- aggregation


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not b:
        return None
    return float(a) / float(b)


def _mean(vals: list[float | None]) -> float | None:
    v = [x for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def summarise(table: int, results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-condition ratios, their means (ours and the paper's), success rates, targets."""
    base = BASELINE[table]
    paper = load_paper_tables()
    rows = []
    for r in results:
        cond = Condition(**r["condition"])
        pv = paper_values(paper, table, cond)
        m = r["methods"]
        if table == 1:
            ours = _ratio(m["one-stage"].get("value"), m[base].get("value"))
            rows.append({"name": r["name"], "length_ratio": ours,
                         "paper_length_ratio": _ratio(pv["one-stage"], pv[base])})
        else:
            row = {"name": r["name"]}
            for k in ("min", "mean", "std"):
                row[f"{k}_ratio"] = _ratio(m["one-stage"].get(k), m[base].get(k))
                row[f"paper_{k}_ratio"] = _ratio(pv["one-stage"][k], pv[base][k])
            rows.append(row)
    keys = ["length_ratio"] if table == 1 else ["min_ratio", "mean_ratio", "std_ratio"]
    summary: dict[str, Any] = {"conditions": len(results), "per_condition": rows}
    for k in keys:
        summary[k] = _mean([row[k] for row in rows])
        summary[f"paper_{k}"] = _mean([row[f"paper_{k}"] for row in rows])
    rates = {}
    for name in (base, "one-stage"):
        vals = [r["methods"][name].get("success_rate", 0.0) for r in results]
        rates[name] = float(np.mean(vals)) if vals else None
    summary["success_rate"] = rates
    checks = {}
    for k, limit in TARGETS[table].items():
        v = summary.get(k)
        checks[k] = {"target": f"<= {limit:g}" if k != "std_ratio" else "< 1",
                     "value": v, "met": None if v is None else bool(v <= limit if k != "std_ratio" else v < limit)}
    if table == 2:  # the brief's target; Table I only reports the rates
        a, b = rates.get("one-stage"), rates.get(base)
        checks["success_rate"] = {"target": f"one-stage >= {base}", "value": [a, b],
                                  "met": None if a is None or b is None else bool(a >= b)}
    summary["targets"] = checks
    return summary


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def markdown(table: int, cfg: CompareConfig, results: list[dict[str, Any]], summary: dict) -> str:
    """The comparison as Markdown (the paper's numbers beside ours)."""
    base = BASELINE[table]
    lines = []
    if table == 1:
        lines += [
            "# Table I: minimal joint-trajectory length, three-phase vs one-stage", "",
            f"Length = sum of squared differences of {_dense()} dense samples (rad^2); "
            f"K_bf range (K, K + {cfg.kbf_width:g}); one-stage best of {cfg.starts} starts; "
            f"three-phase grid `{cfg.three_phase_grid}`.", "",
            "| start (x, z) m | K_bf | paper 3-phase | paper 1-stage | paper ratio "
            "| ours 3-phase | ours 1-stage | ours ratio | 1-stage success |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in results:
            c, m, p = Condition(**r["condition"]), r["methods"], r["paper"]
            lines.append(
                f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {p[base]:.4f} | **{p['one-stage']:.4f}** "
                f"| {p['one-stage'] / p[base]:.2f} | {_fmt(m[base].get('value'))} "
                f"| **{_fmt(m['one-stage'].get('value'))}** "
                f"| {_fmt(_ratio(m['one-stage'].get('value'), m[base].get('value')), 2)} "
                f"| {_fmt(m['one-stage'].get('success_rate'), 2)} |"
            )
    else:
        lines += [
            "# Table II: total time (s), two-stage vs one-stage", "",
            f"{cfg.starts} initial trajectories per condition (all intervals 2 s, seeds "
            f"{cfg.seed}..{cfg.seed + cfg.starts - 1}, the same for both methods); "
            f"statistics over the successful ones; std with ddof=0; K_bf range (K, K + {cfg.kbf_width:g}).",
            "",
            "| start (x, z) m | K_bf | paper 2-stage min/mean/std | paper 1-stage min/mean/std "
            "| ours 2-stage min/mean/std | ours 1-stage min/mean/std | success 2-stage | success 1-stage |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in results:
            c, m, p = Condition(**r["condition"]), r["methods"], r["paper"]

            def trip(d):
                return " / ".join(_fmt(d.get(k), 2) for k in ("min", "mean", "std"))

            lines.append(
                f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {trip(p[base])} | **{trip(p['one-stage'])}** "
                f"| {trip(m[base])} | **{trip(m['one-stage'])}** "
                f"| {m[base]['n_success']}/{cfg.starts} | {m['one-stage']['n_success']}/{cfg.starts} |"
            )
    lines += ["", "## Summary (mean over conditions of the ratio one-stage / baseline)", "",
              "| quantity | paper | ours | target | met |", "|---|---|---|---|---|"]
    for k, chk in summary["targets"].items():
        if k == "success_rate":
            continue
        lines.append(f"| {k} | {_fmt(summary.get('paper_' + k), 3)} | {_fmt(chk['value'], 3)} "
                     f"| {chk['target']} | {_fmt(chk['met'])} |")
    sr = summary["success_rate"]
    chk = summary["targets"].get("success_rate", {"target": "-", "met": None})
    lines.append(f"| success rate (1-stage, {base}) | - | {_fmt(sr['one-stage'], 2)}, "
                 f"{_fmt(sr[base], 2)} | {chk['target']} | {_fmt(chk['met'])} |")
    lines += ["", f"Conditions run: {summary['conditions']} of 12.", ""]
    return "\n".join(lines)


def _dense() -> int:
    from planners.check import DENSE_SAMPLES

    return DENSE_SAMPLES


def write_markdown_atomic(text: str, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------- figure


def _load_plan(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def draw_figure(out_dir: Path, table: int, cond: Condition, path: Path | None = None) -> Path | None:
    """Joint trajectories and bucket paths of both methods for ``cond`` (the paper's Fig.)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planners import one_stage
    from planners.request import PlanRequest

    plans_dir = out_dir / f"table{table}" / "plans" / cond.name
    base = BASELINE[table]
    plans = {m: _load_plan(plans_dir / f"{m}.json") for m in ("one-stage", base)
             if (plans_dir / f"{m}.json").exists()}
    if not plans:
        return None
    setting = one_stage.make_setting(PlanRequest.from_spec(cond.terrain, start_x=cond.x,
                                                           kbf=(cond.kbf, cond.kbf + 0.25)))
    colours = {"one-stage": "tab:red", base: "tab:blue"}
    fig, axes = plt.subplots(2, 1, figsize=(9, 9), gridspec_kw={"height_ratios": [1.3, 1.0]})
    names = ("boom", "stick", "bucket")
    styles = ("-", "--", ":")
    for m, d in plans.items():
        t = np.asarray(d["samples"]["t"])
        q = np.asarray(d["samples"]["q"])
        for j in range(3):  # displacement: the bucket joint's 2-pi wrap differs per method
            axes[0].plot(t, q[:, 1 + j] - q[0, 1 + j], styles[j], color=colours[m],
                         label=f"{m}: {names[j]}")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("joint displacement from the start (rad)")
    axes[0].set_title(f"Joint trajectories, start ({cond.x:g}, {cond.z:g}) m, K_bf = {cond.kbf:g}")
    axes[0].legend(fontsize=7, ncol=2)
    ax = axes[1]
    r_all, z_all = [], []
    for m, d in plans.items():
        tip = np.asarray(d["samples"]["tip"])
        rz = setting.plane.to_plane(tip)
        hv = setting.plane.vec_to_plane(np.asarray(d["samples"]["heading"]))
        r_all.append(rz[:, 0])
        z_all += [rz[:, 1], rz[:, 1] + 0.03 * hv[:, 1]]
        label = f"{m}: length {d['joint_length']:.4f}, {d['duration']:.2f} s, K_bf {d['kbf']:.2f}"
        ax.plot(rz[:, 0], rz[:, 1], color=colours[m], label=label)
        idx = np.linspace(0, len(rz) - 1, 13).astype(int)
        ax.quiver(rz[idx, 0], rz[idx, 1], hv[idx, 0], hv[idx, 1], color=colours[m], angles="xy",
                  scale_units="xy", scale=1 / 0.03, width=0.003, alpha=0.7)
    r = np.concatenate(r_all)
    rr = np.linspace(r.min() - 0.05, r.max() + 0.05, 200)
    ax.plot(rr, setting.terrain.profile(setting.plane, rr)[0], "--", color="0.5", label="terrain")
    z = np.concatenate(z_all)
    ax.set_ylim(z.min() - 0.01, max(z.max(), float(setting.terrain.profile(setting.plane, rr)[0].max())) + 0.01)
    ax.set_aspect("equal")
    ax.set_xlabel("r (m, away from the robot)")
    ax.set_ylabel("z (m)")
    ax.set_title("Bucket-tip paths (arrows: heading)")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.45), ncol=1)
    fig.tight_layout()
    path = path or out_dir / f"table{table}_{cond.name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + f".{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------- driver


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
) -> dict[str, Any]:
    """Run the comparison; returns the table's JSON (also written to ``out_dir``)."""
    from tqdm import tqdm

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
    args = (cfg.to_dict(), str(out))
    if workers <= 1 or len(todo) <= 1:
        for c in todo:
            done[c.name] = run_condition(args[0], dataclasses.asdict(c), args[1])
            bar.set_postfix_str(c.name)
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(run_condition, args[0], dataclasses.asdict(c), args[1]): c
                    for c in todo}
            for f in as_completed(futs):
                c = futs[f]
                done[c.name] = f.result()
                bar.set_postfix_str(c.name)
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


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``compare`` sub-command's options."""
    p.add_argument("--table", type=int, choices=(1, 2), required=True,
                   help="1: length, three-phase vs one-stage; 2: time, two-stage vs one-stage")
    p.add_argument("--starts", type=int, default=5,
                   help="initial trajectories per condition (default 5)")
    p.add_argument("--workers", type=int, default=2, help="processes (1 = in-process)")
    p.add_argument("--out", default="results/compare", help="results folder")
    p.add_argument("--figure", default=None,
                   help="condition to draw (NAME like x0.8_z0_k3, or X,Z,K); default x0.8_z0_k3")
    p.add_argument("--conditions", default=None,
                   help="conditions to run, separated by ';' or spaces (default: all 12)")
    p.add_argument("--seed", type=int, default=0, help="first seed of the initial trajectories")
    p.add_argument("--kbf-width", type=float, default=0.25, help="K_bf range is (K, K + width)")
    p.add_argument("--vmax", type=float, default=None, help="joint velocity cap (rad/s)")
    p.add_argument("--three-phase-grid", default="default", help="default | wide | small")
    p.add_argument("--resume", action="store_true",
                   help="reuse finished condition files of an identical configuration")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_from_args(args: argparse.Namespace) -> int:
    """Entry point of ``python -m planners compare`` (``ValueError`` on bad input)."""
    if args.workers < 1:
        raise ValueError(f"--workers {args.workers} is invalid: it must be >= 1")
    cfg = CompareConfig(table=args.table, starts=args.starts, seed=args.seed,
                        kbf_width=args.kbf_width, vmax=args.vmax,
                        three_phase_grid=args.three_phase_grid)
    conds = None
    if args.conditions:
        conds = [parse_condition(t) for t in args.conditions.replace(";", " ").split()]
    fig = parse_condition(args.figure) if args.figure else None
    if fig is not None and conds is not None and fig not in conds:
        conds.append(fig)
    data = compare(cfg, args.out, conds, args.workers, fig, args.resume, not args.no_progress)
    print(markdown(cfg.table, cfg, data["conditions"], data["summary"]))
    print(f"written: {Path(args.out) / f'table{cfg.table}.json'}, "
          f"{Path(args.out) / f'table{cfg.table}.md'}"
          + (f", {data['figure']}" if data.get("figure") else ""))
    return 0
