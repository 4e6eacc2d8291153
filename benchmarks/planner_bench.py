"""Benchmark of the trajectory planner, every timing also as a ratio to a reference solve.

Usage (from the repository root)::

    python benchmarks/planner_bench.py                                # 12 conditions, length
    python benchmarks/planner_bench.py --objective time --sweep 100   # + 100 random requests
    python benchmarks/planner_bench.py --objective time --method two-stage-length
    python benchmarks/planner_bench.py --objective length --finish-time 5 --solver ipopt

Machine speed here changes from run to run, so every solve time is also reported as
``x ref``: its ratio to the reference SciPy SLSQP solve of the same size
(``../shared/bench/ref_slsqp.py``, its printed median), measured in the same run, before
and after the planner's requests (the ratio uses the mean of the two).

(a) The paper's 12 conditions: start x in {0.6, 0.8} m, terrain ``flat:0`` / ``flat:-0.1``,
fill factor range ``(K, K + 0.25)`` for K in {1, 2, 3}
(:data:`planners.compare.conditions.CONDITIONS`). (b) ``--sweep N`` random requests
(seeded by ``--seed``): terrain ``flat:Z``, ``slope:Z:DEG`` (``|DEG| <= 10``) or
``random:SEED``, Z in [-0.1, 0], start x in [0.55, 0.85] m, K_bf range ``(lo, lo + 0.25)``
with lo in [1, 2.75]. Single start by default (``--starts``); each method's own initial
intervals (2 s for the time objective of ``one-stage`` and for the two-stage methods).
(c) The command line a user types, in fresh processes: ``python -m planners --help`` and
``python -m planners plan ...`` on the first condition (wall time against its
``solve_time_s``).

A plan counts as a success when it passes the dense check and is the method's own result;
a fallback (``extra.fallback``, e.g. ``one-stage-warm`` returning its warm start) is counted
apart. The JSON written to ``--out`` (median, p90, max, success, fallbacks, per-condition
durations and solve times) is rewritten atomically after every request; a Markdown copy
of the tables goes next to it (``.md``). The planner is only measured, never tuned here.
``--workers N --backend ray [--ray-address HOST:PORT]`` solves the requests on Ray actors
(:mod:`excav_gym.parallel`) instead of the process pool: the same records, other timings.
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
import functools  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(ROOT))

from excav_gym.fileio import write_json_atomic, write_text_atomic  # noqa: E402
from planners.backends import add_backend_arguments, check_backend_arguments  # noqa: E402

REF_SCRIPT = ROOT.parent / "shared" / "bench" / "ref_slsqp.py"
"""The reference solve (prints its median wall time in seconds)."""

TARGETS: dict[str, dict[str, float]] = {
    "time": {"median_x_ref": 10.0, "p90_x_ref": 30.0, "success_rate": 0.98},
    "length": {"median_x_ref": 3.0, "success_rate": 1.0},
    "finish": {"median_x_ref": 10.0, "success_rate": 1.0},
}
"""Issue 12's targets per kind of request (``finish``: a fixed ``--finish-time``)."""
CLI_TARGETS = {"help_s": 0.5, "plan_overhead_s": 1.0}
"""``--help`` wall time (s); a plan call's wall time minus its solve time (s)."""


# --------------------------------------------------------------------- requests
def paper_conditions() -> list[dict[str, Any]]:
    """The paper's 12 test conditions as plain request specs (seed 0)."""
    from planners.compare.conditions import CONDITIONS

    return [{"group": "paper", "name": c.name, "terrain": c.terrain, "start_x": c.x,
             "kbf": [c.kbf, c.kbf + 0.25], "seed": 0} for c in CONDITIONS]


def sweep_requests(n: int, seed: int) -> list[dict[str, Any]]:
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
        out.append({"group": "sweep", "name": f"sweep {i}", "terrain": terrain,
                    "start_x": round(float(rng.uniform(0.55, 0.85)), 4),
                    "kbf": [lo, round(lo + 0.25, 3)], "seed": i})
    return out


def run_one(spec: dict[str, Any], opts: dict[str, Any]) -> dict[str, Any]:
    """Plan one request spec with ``opts`` (method, objective, solver, starts, finish_time,
    vmax); returns a flat, JSON-ready record (a bad request is status ``error``)."""
    from planners.methods import get_method
    from planners.request import PlanRequest
    from planners.threads import solver_threads

    rec = {**spec, "method": opts["method"]}
    t0 = time.perf_counter()
    try:
        req = PlanRequest.from_spec(
            spec["terrain"], start_x=spec["start_x"], kbf=tuple(spec["kbf"]),
            objective=opts["objective"], seed=spec["seed"], n_starts=opts["starts"],
            solver=opts["solver"], finish_time=opts["finish_time"], vmax=opts["vmax"],
        )
        planner = get_method(opts["method"])
        with solver_threads(opts["threads"]):
            res = planner(req)
    except ValueError as err:
        rec.update(status="error", message=str(err), fallback=False,
                   solve_time_s=time.perf_counter() - t0, iterations=0, max_violation=None,
                   kbf_achieved=None, duration=None, joint_length=None, starts=0)
        return rec
    mv = res.max_violation
    has = bool(res.samples)
    rec.update(
        status=res.status, message=res.message, fallback=bool(res.extra.get("fallback", False)),
        solve_time_s=float(res.solve_time_s), iterations=int(res.iterations),
        max_violation=float(mv) if np.isfinite(mv) else None,
        kbf_achieved=float(res.kbf) if has else None,
        duration=float(res.duration) if has else None,
        joint_length=float(res.joint_length) if has else None,
        starts=int(res.extra.get("starts", 0)),
    )
    return rec


def is_success(rec: dict[str, Any]) -> bool:
    """The method's own plan passed the dense check (a fallback does not count)."""
    return rec["status"] == "success" and not rec.get("fallback", False)


# --------------------------------------------------------------------- reference and CLI
def reference_solve(script: Path = REF_SCRIPT) -> float | None:
    """The reference solve's median (s), run in a fresh process; ``None`` if unavailable."""
    if not script.exists():
        return None
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    try:
        return float(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return None


def _planners_cli(*args: str, timeout: float = 600.0) -> tuple[float, subprocess.CompletedProcess]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.setdefault("MPLBACKEND", "Agg")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "planners", *args], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=timeout)
    return time.perf_counter() - t0, p


def cli_timings(spec: dict[str, Any], opts: dict[str, Any], plans: int) -> dict[str, Any]:
    """Wall times of ``python -m planners --help`` (median of 3) and of ``plans`` calls
    of ``python -m planners plan`` on ``spec``, each against the plan's ``solve_time_s``."""
    helps = [_planners_cli("--help")[0] for _ in range(3)]
    out: dict[str, Any] = {"help_s": statistics.median(helps), "help_runs_s": helps, "plan": []}
    kbf = ",".join(f"{v:g}" for v in spec["kbf"])
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(plans):
            path = Path(tmp) / f"plan{i}.json"
            args = ["plan", "--terrain", spec["terrain"], "--start-x", f"{spec['start_x']:g}",
                    "--kbf", kbf, "--objective", opts["objective"], "--method", opts["method"],
                    "--solver", opts["solver"], "--starts", str(opts["starts"]),
                    "--seed", str(spec["seed"]), "--out", str(path)]
            if opts["finish_time"] is not None:
                args += ["--finish-time", f"{opts['finish_time']:g}"]
            if opts["vmax"] is not None:
                args += ["--vmax", f"{opts['vmax']:g}"]
            wall, p = _planners_cli(*args)
            rec: dict[str, Any] = {"command": "python -m planners " + " ".join(args[:-2]),
                                   "returncode": p.returncode, "wall_s": wall}
            if path.exists():
                d = json.loads(path.read_text())
                rec.update(status=d["status"], solve_time_s=d["solve_time_s"],
                           overhead_s=wall - d["solve_time_s"])
            else:
                rec["stderr"] = p.stderr.strip()[-300:]
            out["plan"].append(rec)
    return out


# --------------------------------------------------------------------- statistics
def summarize(records: list[dict[str, Any]], ref: float | None) -> dict[str, Any]:
    """Success, fallbacks, solve-time median/p90/max (s and x ref), median iterations."""
    n = len(records)
    if n == 0:
        return {"n": 0}
    s = np.array([r["solve_time_s"] for r in records])
    ok = [r for r in records if is_success(r)]
    durations = [r["duration"] for r in ok]
    viol = [r["max_violation"] for r in ok if r["max_violation"] is not None]
    out = {
        "n": n, "success": len(ok), "success_rate": len(ok) / n,
        "fallbacks": sum(bool(r.get("fallback")) and r["status"] == "success" for r in records),
        "median_s": float(np.median(s)), "p90_s": float(np.percentile(s, 90)),
        "max_s": float(s.max()),
        "median_iterations": float(np.median([r["iterations"] for r in records])),
        "median_starts": float(np.median([r["starts"] for r in records])),
        "mean_duration": float(np.mean(durations)) if durations else None,
        "worst_violation_success": float(max(viol)) if viol else None,
        "statuses": {k: sum(r["status"] == k for r in records)
                     for k in sorted({r["status"] for r in records})},
    }
    for k in ("median", "p90", "max"):
        out[f"{k}_x_ref"] = out[f"{k}_s"] / ref if ref else None
    return out


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def targets_met(summary: dict[str, Any], kind: str) -> dict[str, dict[str, Any]]:
    """Each target of ``kind`` against a group's summary."""
    out = {}
    for k, limit in TARGETS[kind].items():
        v = summary.get(k)
        met = None if v is None else bool(v >= limit if k == "success_rate" else v <= limit)
        out[k] = {"target": f">= {limit:g}" if k == "success_rate" else f"<= {limit:g}",
                  "value": v, "met": met}
    return out


def table(data: dict[str, Any]) -> str:
    """Markdown tables: per group with targets, per request (paper), the command line."""
    ref, kind = data["reference_s"], data["config"]["kind"]
    t = TARGETS[kind]
    lines = [
        f"Reference solve: {_fmt(ref, '.4f')} s (before {_fmt(data['reference_runs_s'][0], '.4f')}, "
        f"after {_fmt(data['reference_runs_s'][-1], '.4f')}); method `{data['config']['method']}`, "
        f"objective `{data['config']['objective']}`, solver `{data['config']['solver']}`, "
        f"{data['config']['starts']} start(s).", "",
        "| group | n | success | fallbacks | median s (x ref) | p90 s (x ref) | max s (x ref) | "
        "median it | mean T (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g, s in data["summary"].items():
        if not s.get("n"):
            continue
        lines.append(
            f"| {g} | {s['n']} | {s['success']}/{s['n']} ({100 * s['success_rate']:.0f}%, "
            f"target >= {100 * t['success_rate']:.0f}%) | {s['fallbacks']} "
            f"| {s['median_s']:.3f} ({_fmt(s['median_x_ref'], '.1f')}, target <= {t['median_x_ref']:g}) "
            f"| {s['p90_s']:.3f} ({_fmt(s['p90_x_ref'], '.1f')}"
            + (f", target <= {t['p90_x_ref']:g}" if "p90_x_ref" in t else "") + ") "
            f"| {s['max_s']:.3f} ({_fmt(s['max_x_ref'], '.1f')}) | {s['median_iterations']:.0f} "
            f"| {_fmt(s['mean_duration'], '.3f')} |"
        )
    paper = [r for r in data["results"] if r["group"] == "paper"]
    if paper:
        lines += ["", "| condition | status | T (s) | solve s | x ref | it | K_bf | max viol |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in paper:
            status = r["status"] + (" (fallback)" if r.get("fallback") else "")
            xr = r["solve_time_s"] / ref if ref else None
            lines.append(
                f"| {r['name']} | {status} | {_fmt(r['duration'], '.3f')} | {r['solve_time_s']:.3f} "
                f"| {_fmt(xr, '.1f')} | {r['iterations']} | {_fmt(r['kbf_achieved'], '.3f')} "
                f"| {_fmt(r['max_violation'], '.2g')} |"
            )
    cli = data.get("cli")
    if cli:
        lines += ["", f"Command line: `python -m planners --help` {cli['help_s']:.3f} s "
                  f"(median of 3; target <= {CLI_TARGETS['help_s']:g} s)."]
        for p in cli["plan"]:
            if "solve_time_s" in p:
                lines.append(f"`{p['command']}`: wall {p['wall_s']:.3f} s, solve "
                             f"{p['solve_time_s']:.3f} s, overhead {p['overhead_s']:.3f} s "
                             f"(target <= {CLI_TARGETS['plan_overhead_s']:g} s); {p['status']}.")
            else:
                lines.append(f"`{p['command']}`: exit {p['returncode']}: {p.get('stderr', '')}")
    bad = [r for r in data["results"] if not is_success(r)]
    if bad:
        lines += ["", "Not successful:", ""]
        lines += [f"- {r['name']} ({r['terrain']}, x={r['start_x']}, K_bf={r['kbf']}): "
                  f"{r['status']}{' (fallback)' if r.get('fallback') else ''}: {r['message']}"
                  for r in bad]
    return "\n".join(lines)


# --------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objective", default="length", help="planner objective (default length)")
    p.add_argument("--method", default="one-stage", help="planning method (default one-stage)")
    p.add_argument("--solver", default="slsqp", help="slsqp (default) | ipopt")
    p.add_argument("--finish-time", type=float, default=None, help="fixed total time (s)")
    p.add_argument("--vmax", type=float, default=None, help="joint velocity cap (rad/s)")
    p.add_argument("--starts", type=int, default=1, help="multi-starts per request (default 1)")
    p.add_argument("--sweep", type=int, default=0, help="random requests (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random sweep")
    p.add_argument("--no-paper", action="store_true", help="skip the paper's 12 conditions")
    p.add_argument("--limit", type=int, default=None, help="only the first N paper conditions")
    p.add_argument("--cli", type=int, default=1,
                   help="command-line plan calls to time (default 1; 0: no command-line timing)")
    p.add_argument("--ref", default=str(REF_SCRIPT), help="reference solve script")
    p.add_argument("--workers", type=int, default=1,
                   help="parallel workers: processes or Ray actors (default 1)")
    p.add_argument("--threads", default=None,
                   help="BLAS threads per solve (default $EXCAV_SOLVER_THREADS or 1; 0: no limit)")
    p.add_argument("--limit-threads", action="store_true",
                   help="also set the *_NUM_THREADS variables to 1 before numpy loads")
    p.add_argument("--out", default="results/planner_bench.json", help="JSON to write")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(p)
    return p


def _validate(args: argparse.Namespace) -> None:
    from planners.methods import METHODS
    from planners.objectives import OBJECTIVES
    from planners.request import SOLVERS
    from planners.threads import parse_threads

    if args.sweep < 0 or args.workers < 1 or args.starts < 1 or args.cli < 0:
        raise ValueError("--sweep and --cli must be >= 0, --workers and --starts >= 1")
    if args.objective not in OBJECTIVES:
        raise ValueError(f"--objective {args.objective!r} is unknown; allowed: {', '.join(OBJECTIVES)}")
    if args.method not in METHODS:
        raise ValueError(f"--method {args.method!r} is unknown; allowed: {', '.join(METHODS)}")
    if args.solver not in SOLVERS:
        raise ValueError(f"--solver {args.solver!r} is unknown; allowed: {', '.join(SOLVERS)}")
    parse_threads(args.threads)
    check_backend_arguments(args)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _validate(args)
    except ValueError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    from tqdm import tqdm

    opts = {"method": args.method, "objective": args.objective, "solver": args.solver,
            "starts": args.starts, "finish_time": args.finish_time, "vmax": args.vmax,
            "threads": args.threads}
    specs = [] if args.no_paper else paper_conditions()[: args.limit]
    specs += sweep_requests(args.sweep, args.seed)
    out = Path(args.out)
    kind = "finish" if args.finish_time is not None else args.objective
    config = {
        "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
        **opts, "kind": kind, "sweep": args.sweep, "seed": args.seed, "paper": not args.no_paper,
        "workers": args.workers, "backend": args.backend, "ray_address": args.ray_address,
        "limit_threads": args.limit_threads,
        "threads_env": {v: os.environ.get(v) for v in (*_THREAD_VARS, "EXCAV_SOLVER_THREADS")
                        if v in os.environ},
        "cpu_count": os.cpu_count(), "python": platform.python_version(),
        "machine": platform.platform(), "targets": TARGETS[kind], "cli_targets": CLI_TARGETS,
        "loadavg_start": list(os.getloadavg()),
    }
    ref_runs = [reference_solve(Path(args.ref))]
    records: list[dict[str, Any]] = []
    started = time.time()
    data: dict[str, Any] = {}

    def save(done: bool) -> None:
        runs = [r for r in ref_runs if r is not None]
        ref = float(np.mean(runs)) if runs else None
        groups = {g: summarize([r for r in records if r["group"] == g], ref)
                  for g in ("paper", "sweep")}
        config["loadavg_now"] = list(os.getloadavg())
        for r in records:
            r["x_ref"] = r["solve_time_s"] / ref if ref else None
        data.update(config=config, complete=done, elapsed_s=time.time() - started,
                    reference_s=ref, reference_runs_s=ref_runs, summary=groups,
                    targets={g: targets_met(s, kind) for g, s in groups.items() if s.get("n")},
                    durations={r["name"]: r["duration"] if is_success(r) else None
                               for r in records if r["group"] == "paper"},
                    results=records)
        write_json_atomic(out, data)

    bar = tqdm(total=len(specs), desc="planner bench", unit="req", disable=args.no_progress)

    def finish(rec: dict[str, Any]) -> None:
        records.append(rec)
        ok = sum(is_success(r) for r in records)
        bar.set_postfix_str(f"ok {ok}/{len(records)}, last {rec['solve_time_s']:.2f} s")
        bar.update()
        save(False)

    from excav_gym.parallel import open_pool

    try:  # --workers 1 on the process pool: in this process
        with open_pool(args.backend, args.workers, functools.partial(run_one, opts=opts),
                       address=args.ray_address) as pool:
            for _, rec in pool.imap(specs):
                finish(rec)
    finally:
        bar.close()
    order = {s["name"]: i for i, s in enumerate(specs)}
    records.sort(key=lambda r: order[r["name"]])
    if args.cli:
        data["cli"] = cli_timings((specs or paper_conditions())[0], opts, args.cli)
    ref_runs.append(reference_solve(Path(args.ref)))
    save(True)
    text = table(data)
    md = out.with_suffix(".md")
    write_text_atomic(md, f"# Planner benchmark\n\n`{config['command']}`\n\n{text}\n")
    print(text)
    print(f"\nwrote {out} and {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
