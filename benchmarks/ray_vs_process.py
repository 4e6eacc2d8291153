"""The same planner sweep on the process pool and on a local Ray: wall times and their ratio.

Usage (from the repository root)::

    python benchmarks/ray_vs_process.py                       # 12 paper conditions + 8 random
    python benchmarks/ray_vs_process.py --sweep 2 --no-paper --rounds 1   # seconds

Runs ``benchmarks/planner_bench.py`` (``--workers`` workers, no command-line timing, no
reference solve) in fresh processes, ``--rounds`` times per backend, alternating
``process`` and ``ray`` so that a change in the machine's load hits both; each wall time
is the whole command (Ray's start-up and shut-down included), and once per backend
with no requests (the fixed cost, mostly a Ray's start-up). Checks that both backends
produced the same records (everything but the timings) and writes the table to
``--out`` (``.json`` and ``.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from excav_gym.fileio import write_json_atomic, write_text_atomic  # noqa: E402

BACKENDS = ("process", "ray")
TIMINGS = ("solve_time_s", "x_ref")


def _bench(backend: str, out: Path, args: argparse.Namespace,
           empty: bool = False) -> tuple[float, list[dict]]:
    cmd = [sys.executable, str(ROOT / "benchmarks" / "planner_bench.py"), "--workers",
           str(args.workers), "--backend", backend, "--sweep", str(0 if empty else args.sweep),
           "--cli", "0", "--ref", "/nonexistent", "--no-progress", "--out", str(out)]
    if args.no_paper or empty:
        cmd.append("--no-paper")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"planner_bench --backend {backend} failed: {p.stderr.strip()[-500:]}")
    recs = json.loads(out.read_text())["results"]
    return wall, [{k: v for k, v in r.items() if k not in TIMINGS} for r in recs]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--sweep", type=int, default=8, help="random requests beside the paper's 12")
    p.add_argument("--no-paper", action="store_true", help="only the random requests")
    p.add_argument("--rounds", type=int, default=2, help="runs per backend (default 2)")
    p.add_argument("--out", default="docs/results/ray_vs_process.json")
    a = p.parse_args(argv)
    load0 = list(os.getloadavg())
    walls: dict[str, list[float]] = {b: [] for b in BACKENDS}
    records: dict[str, list] = {}
    empty: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for b in BACKENDS:  # no requests: the command's fixed cost (a Ray's start-up)
            empty[b] = _bench(b, Path(tmp) / f"{b}_empty.json", a, empty=True)[0]
            print(f"no requests: {b} {empty[b]:.1f} s", flush=True)
        for r in range(a.rounds):
            for b in BACKENDS:
                wall, recs = _bench(b, Path(tmp) / f"{b}{r}.json", a)
                walls[b].append(wall)
                records.setdefault(b, recs)
                print(f"round {r + 1}: {b} {wall:.1f} s", flush=True)
    same = records["process"] == records["ray"]
    med = {b: statistics.median(w) for b, w in walls.items()}
    n = len(records["process"])
    rows = [f"| {b} | " + ", ".join(f"{w:.1f}" for w in walls[b]) + f" | {med[b]:.1f} "
            f"| {empty[b]:.1f} |" for b in BACKENDS]
    what = "the paper's 12 conditions + " if not a.no_paper else ""
    spread = max((max(w) - min(w)) / med[b] for b, w in walls.items())
    extra = (med["ray"] - empty["ray"]) / max(med["process"] - empty["process"], 1e-9)
    data = {
        "requests": n, "workers": a.workers, "sweep": a.sweep, "paper": not a.no_paper,
        "rounds": a.rounds, "wall_s": walls, "median_wall_s": med, "no_requests_wall_s": empty,
        "ratio_ray_over_process": med["ray"] / med["process"], "identical_records": same,
        "ratio_without_fixed_cost": extra,
        "loadavg_start": load0, "loadavg_end": list(os.getloadavg()),
        "cpu_count": os.cpu_count(), "machine": platform.platform(),
        "python": platform.python_version(),
        "command": " ".join(["python benchmarks/ray_vs_process.py",
                             *(argv if argv is not None else sys.argv[1:])]),
    }
    out = Path(a.out)
    write_json_atomic(out, data)
    md = "\n".join([
        "# The same planner sweep on the process pool and on Ray", "",
        f"`{data['command']}`: `benchmarks/planner_bench.py` on {n} requests "
        f"({what}{a.sweep} random), "
        f"{a.workers} workers, {a.rounds} run(s) per backend alternating; each wall time is "
        "the whole command (a local Ray's start-up and shut-down included).", "",
        "| backend | wall s (each run) | median wall s | wall s with no requests |",
        "|---|---|---|---|", *rows, "",
        f"Ratio ray / process: **{data['ratio_ray_over_process']:.2f}**. Records identical "
        f"(everything but the timings): {'yes' if same else 'NO'}. Less each backend's "
        f"fixed cost (the same command with no requests): {extra:.2f} (not a clean split: "
        "part of a Ray's start-up overlaps work that the runs with requests do anyway, so "
        "this understates Ray's cost; read it as: Ray's overhead is its start-up, not a "
        "cost per request).", "",
        f"Machine: {os.cpu_count()} cores shared with other work (load average "
        f"{load0[0]:.2f} at the start, {data['loadavg_end'][0]:.2f} at the end): the runs "
        f"of one backend spread by up to {100 * spread:.0f} % of their median, the noise "
        "of these ratios.", ""])
    write_text_atomic(out.with_suffix(".md"), md)
    print(md)
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
