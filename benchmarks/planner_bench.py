"""Benchmark of the trajectory planner: the paper's 12 conditions and a seeded random sweep.

Usage (from the repository root)::

    PYTHONPATH=. python benchmarks/planner_bench.py                  # 12 conditions + 100 sweep
    PYTHONPATH=. python benchmarks/planner_bench.py --sweep 20 --limit-threads
    PYTHONPATH=. python benchmarks/planner_bench.py --no-paper --sweep 100 --workers 2 \
        --out results/planner_bench_full.json

(a) The paper's conditions: start x in {0.6, 0.8} m, terrain ``flat:0`` / ``flat:-0.1``,
fill factor range ``(K, K + 0.25)`` for K in {1, 2, 3}. (b) ``--sweep N`` random requests
(seeded by ``--seed``): terrain ``flat:Z``, ``slope:Z:DEG`` (``|DEG| <= 10``) or
``random:SEED``, Z in [-0.1, 0], start x in [0.55, 0.85] m, K_bf range ``(lo, lo + 0.25)``
with lo in [1, 2.75].

The planner is only measured, never tuned here. Solve times are the planner's own
``solve_time_s`` over every request of a group (failures included). The JSON written to
``--out`` is rewritten atomically after every finished request, so an interrupted run keeps
what it had; a Markdown copy of the table goes next to it (``.md``).
"""

from __future__ import annotations

import os
import sys

# "--limit-threads" must act before numpy (and its BLAS) is imported anywhere.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
if __name__ == "__main__" and "--limit-threads" in sys.argv:
    for _v in _THREAD_VARS:
        os.environ[_v] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from excav_gym.fileio import write_json_atomic, write_text_atomic  # noqa: E402

TARGETS = {
    "paper_success": 12,  # of the 12 conditions
    "sweep_success": 0.98,
    "median_ms": 150.0,
    "p90_ms": 500.0,
}
"""What the planner is meant to reach (printed beside the measurement)."""


# --------------------------------------------------------------------- requests
def paper_conditions(objective: str) -> list[dict[str, Any]]:
    """The paper's 12 test conditions as plain request specs."""
    out = []
    for x in (0.6, 0.8):
        for z in (0.0, -0.1):
            for k in (1.0, 2.0, 3.0):
                out.append({
                    "group": "paper",
                    "name": f"x={x:g} flat:{z:g} K={k:g}",
                    "terrain": f"flat:{z:g}",
                    "start_x": x,
                    "kbf": [k, k + 0.25],
                    "objective": objective,
                    "seed": 0,
                })
    return out


def sweep_requests(n: int, seed: int, objective: str) -> list[dict[str, Any]]:
    """``n`` random request specs, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kind = ("flat", "slope", "random")[int(rng.integers(3))]
        z = round(float(rng.uniform(-0.1, 0.0)), 4)
        if kind == "flat":
            terrain = f"flat:{z:g}"
        elif kind == "slope":
            terrain = f"slope:{z:g}:{round(float(rng.uniform(-10.0, 10.0)), 2):g}"
        else:
            terrain = f"random:{int(rng.integers(0, 1_000_000))}"
        lo = round(float(rng.uniform(1.0, 2.75)), 3)
        out.append({
            "group": "sweep",
            "name": f"sweep {i}",
            "terrain": terrain,
            "start_x": round(float(rng.uniform(0.55, 0.85)), 4),
            "kbf": [lo, round(lo + 0.25, 3)],
            "objective": objective,
            "seed": i,
        })
    return out


def run_one(spec: dict[str, Any], method: str = "one-stage") -> dict[str, Any]:
    """Plan one request spec; returns a flat, JSON-ready record (never raises ValueError)."""
    from planners.methods import get_method
    from planners.request import PlanRequest

    rec = dict(spec)
    rec["method"] = method
    t0 = time.perf_counter()
    try:
        req = PlanRequest.from_spec(
            spec["terrain"], start_x=spec["start_x"], kbf=tuple(spec["kbf"]),
            objective=spec["objective"], seed=spec["seed"],
        )
        res = get_method(method)(req)
    except ValueError as err:
        rec.update(status="error", message=str(err), wall_s=time.perf_counter() - t0,
                   solve_time_s=time.perf_counter() - t0, iterations=0, max_violation=None,
                   kbf_achieved=None, duration=None, joint_length=None, starts=0)
        return rec
    wall = time.perf_counter() - t0
    mv = res.max_violation
    rec.update(
        status=res.status,
        message=res.message,
        wall_s=wall,
        solve_time_s=float(res.solve_time_s),
        iterations=int(res.iterations),
        max_violation=float(mv) if np.isfinite(mv) else None,
        kbf_achieved=float(res.kbf) if res.samples else None,
        duration=float(res.duration) if res.samples else None,
        joint_length=float(res.joint_length) if res.samples else None,
        starts=int(res.extra.get("starts", 0)),
    )
    return rec


# --------------------------------------------------------------------- statistics
def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, solve-time median/p90 (ms), median iterations, worst success violation."""
    n = len(records)
    if n == 0:
        return {"n": 0}
    ok = [r for r in records if r["status"] == "success"]
    ms = np.array([1e3 * r["solve_time_s"] for r in records])
    ok_ms = np.array([1e3 * r["solve_time_s"] for r in ok]) if ok else np.zeros(0)
    viol = [r["max_violation"] for r in ok if r["max_violation"] is not None]
    return {
        "n": n,
        "success": len(ok),
        "success_rate": len(ok) / n,
        "median_ms": float(np.median(ms)),
        "p90_ms": float(np.percentile(ms, 90)),
        "max_ms": float(ms.max()),
        "median_ms_success": float(np.median(ok_ms)) if ok else None,
        "median_iterations": float(np.median([r["iterations"] for r in records])),
        "median_starts": float(np.median([r["starts"] for r in records])),
        "worst_violation_success": float(max(viol)) if viol else None,
        "statuses": {s: sum(r["status"] == s for r in records)
                     for s in sorted({r["status"] for r in records})},
    }


def _fmt(v: Any, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def table(summary: dict[str, dict[str, Any]], records: list[dict[str, Any]]) -> str:
    """Markdown tables: per group with targets, then per paper condition."""
    t = TARGETS
    lines = [
        "| group | n | success | target | median ms | p90 ms | max ms | median it | "
        "median starts | worst viol (succ.) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g, s in summary.items():
        if not s.get("n"):
            continue
        target = (f"{t['paper_success']}/12" if g == "paper"
                  else f">= {100 * t['sweep_success']:.0f}%")
        lines.append(
            f"| {g} | {s['n']} | {s['success']}/{s['n']} ({100 * s['success_rate']:.0f}%) | "
            f"{target} | {s['median_ms']:.0f} (<= {t['median_ms']:.0f}) | "
            f"{s['p90_ms']:.0f} (<= {t['p90_ms']:.0f}) | {s['max_ms']:.0f} | "
            f"{s['median_iterations']:.0f} | {s['median_starts']:.0f} | "
            f"{_fmt(s['worst_violation_success'], '.2g')} |"
        )
    paper = [r for r in records if r["group"] == "paper"]
    if paper:
        lines += [
            "",
            "| condition | status | solve ms | it | starts | K_bf | range | T (s) | "
            "length | max viol |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(paper, key=lambda r: r["name"]):
            lines.append(
                f"| {r['name']} | {r['status']} | {1e3 * r['solve_time_s']:.0f} | "
                f"{r['iterations']} | {r['starts']} | {_fmt(r['kbf_achieved'], '.3f')} | "
                f"[{r['kbf'][0]:g}, {r['kbf'][1]:g}] | {_fmt(r['duration'], '.2f')} | "
                f"{_fmt(r['joint_length'], '.4f')} | {_fmt(r['max_violation'], '.2g')} |"
            )
    bad = [r for r in records if r["status"] != "success"]
    if bad:
        lines += ["", "Not successful:", ""]
        for r in bad:
            lines.append(
                f"- {r['name']} ({r['terrain']}, x={r['start_x']}, K_bf={r['kbf']}): "
                f"{r['status']}: {r['message']}"
            )
    return "\n".join(lines)


# --------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objective", default="length", help="planner objective (default length)")
    p.add_argument("--method", default="one-stage", help="planning method (default one-stage)")
    p.add_argument("--sweep", type=int, default=100, help="random requests (default 100; 0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random sweep")
    p.add_argument("--no-paper", action="store_true", help="skip the paper's 12 conditions")
    p.add_argument("--workers", type=int, default=1, help="process pool size (default 1)")
    p.add_argument("--limit-threads", action="store_true",
                   help="force single-threaded BLAS/OpenMP (target is one core)")
    p.add_argument("--out", default="results/planner_bench.json", help="JSON to write")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.sweep < 0 or args.workers < 1:
        sys.stderr.write("error: --sweep must be >= 0 and --workers >= 1\n")
        return 2
    from planners.methods import METHODS
    from planners.objectives import OBJECTIVES

    if args.objective not in OBJECTIVES or args.method not in METHODS:
        sys.stderr.write(
            f"error: objective must be one of {', '.join(OBJECTIVES)} and method one of "
            f"{', '.join(sorted(METHODS))}\n"
        )
        return 2
    from tqdm import tqdm

    specs = [] if args.no_paper else paper_conditions(args.objective)
    specs += sweep_requests(args.sweep, args.seed, args.objective)
    out = Path(args.out)
    config = {
        "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
        "objective": args.objective,
        "method": args.method,
        "sweep": args.sweep,
        "seed": args.seed,
        "paper": not args.no_paper,
        "workers": args.workers,
        "limit_threads": args.limit_threads,
        "threads_env": {v: os.environ.get(v) for v in _THREAD_VARS if v in os.environ},
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "machine": platform.platform(),
        "targets": TARGETS,
        "loadavg_start": list(os.getloadavg()),
    }
    records: list[dict[str, Any]] = []
    started = time.time()

    def save(done: bool) -> dict[str, Any]:
        groups = {g: summarize([r for r in records if r["group"] == g]) for g in ("paper", "sweep")}
        config["loadavg_now"] = list(os.getloadavg())
        data = {"config": config, "complete": done, "elapsed_s": time.time() - started,
                "summary": groups, "results": records}
        write_json_atomic(out, data)
        return groups

    bar = tqdm(total=len(specs), desc="planner bench", unit="req", disable=args.no_progress)

    def finish(rec: dict[str, Any]) -> None:
        records.append(rec)
        ok = sum(r["status"] == "success" for r in records)
        bar.set_postfix_str(f"ok {ok}/{len(records)}, last {1e3 * rec['solve_time_s']:.0f} ms")
        bar.update()
        save(False)

    try:
        if args.workers == 1:
            for spec in specs:
                finish(run_one(spec, args.method))
        else:
            with ProcessPoolExecutor(args.workers) as pool:
                futs = [pool.submit(run_one, s, args.method) for s in specs]
                for f in as_completed(futs):
                    finish(f.result())
    finally:
        bar.close()
    order = {s["name"]: i for i, s in enumerate(specs)}
    records.sort(key=lambda r: order[r["name"]])
    summary = save(True)
    text = table(summary, records)
    md = out.with_suffix(".md")
    write_text_atomic(md, f"# Planner benchmark\n\n`{config['command']}`\n\n{text}\n")
    print(text)
    print(f"\nwrote {out} and {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
