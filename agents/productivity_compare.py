"""Paired comparison of two ``python -m agents.productivity`` runs on the same seeded terrains.

``python -m agents.productivity_compare A_DIR B_DIR [B2_DIR ...] [--json OUT]`` reads each
folder's ``results.json``, matches episodes by terrain seed and prints, per comparison
``A vs B``: success counts, mean cycles and total time (s) with the relative change, the
paired mean differences (A minus B) with a percentile-bootstrap 95 % CI, how many terrains
A finishes in fewer / more cycles, the seeds only one of them solves, and the rule cost per
cycle of each, and the long episodes (:data:`LONG_CYCLES`) apart. With several ``A`` runs
(``--pairs``), one more row pools them (e.g. training seeds of a scheduler against the same
procedure). ``--cycles`` adds where each run's cycles
and rule cost went (:func:`cycle_breakdown`: completed digs, digs that ended otherwise by
reason, requests that ran no dig).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

BOOTSTRAP = 10_000
"""Bootstrap resamples of the paired differences."""

LONG_CYCLES = 6
"""An episode of at least this many cycles is a *long* one (three times the two digs most
terrains take; mostly repeated requests the planner cannot plan, up to ``max_cycles``). A
mean over 30 terrains moves by about 0.33 cycles per 12-cycle episode, so the paired record
also counts long episodes and gives the mean cycles over the terrains where neither run is
long (``short_mean_cycles``)."""


def load(run: Path) -> dict[int, dict]:
    """Episodes of a productivity run folder, by terrain seed."""
    path = Path(run) / "results.json"
    if not path.is_file():
        raise ValueError(f"{run}: no results.json (a python -m agents.productivity --out folder)")
    eps = json.loads(path.read_text())["episodes"]
    return {int(e["seed"]): e for e in eps}


def bootstrap_ci(d: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap 95 % CI of the mean of ``d``."""
    if d.size == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, (BOOTSTRAP, d.size))].mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def cost_per_cycle(eps: list[dict]) -> float:
    """Mean over episodes of rule cost / cycles (the scheduler table's column)."""
    return float(np.mean([e["cost"] / max(e["cycles"], 1) for e in eps]))


def paired(a: dict[int, dict], b: dict[int, dict]) -> dict:
    """``a`` minus ``b`` over the seeds both ran (``ValueError`` if none)."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        raise ValueError("the two runs share no terrain seed")
    ea, eb = [a[s] for s in seeds], [b[s] for s in seeds]
    dc = np.array([x["cycles"] - y["cycles"] for x, y in zip(ea, eb, strict=True)], float)
    dt = np.array([x["total_time"] - y["total_time"] for x, y in zip(ea, eb, strict=True)], float)
    mean = lambda eps, k: float(np.mean([e[k] for e in eps]))  # noqa: E731
    return {
        "n": len(seeds),
        "success": [sum(bool(e["success"]) for e in ea), sum(bool(e["success"]) for e in eb)],
        "mean_cycles": [mean(ea, "cycles"), mean(eb, "cycles")],
        "mean_total_time": [mean(ea, "total_time"), mean(eb, "total_time")],
        "cost_per_cycle": [cost_per_cycle(ea), cost_per_cycle(eb)],
        "mean_dcycles": float(dc.mean()), "ci_dcycles": bootstrap_ci(dc),
        "mean_dtime": float(dt.mean()), "ci_dtime": bootstrap_ci(dt),
        "fewer_cycles": int(np.sum(dc < 0)), "more_cycles": int(np.sum(dc > 0)),
        "only_a": [s for s, x, y in zip(seeds, ea, eb, strict=True) if x["success"] and not y["success"]],
        "only_b": [s for s, x, y in zip(seeds, ea, eb, strict=True) if y["success"] and not x["success"]],
        "long": [sum(e["cycles"] >= LONG_CYCLES for e in eps) for eps in (ea, eb)],
        "short_mean_cycles": _short_means(ea, eb),
    }


def _short_means(ea: list[dict], eb: list[dict]) -> list[float]:
    """Mean cycles of ``a`` and ``b`` over the terrains where neither episode is long
    (:data:`LONG_CYCLES`); NaN when there is no such terrain."""
    keep = [(x["cycles"], y["cycles"]) for x, y in zip(ea, eb, strict=True)
            if x["cycles"] < LONG_CYCLES and y["cycles"] < LONG_CYCLES]
    if not keep:
        return [float("nan"), float("nan")]
    return [float(np.mean([k[0] for k in keep])), float(np.mean([k[1] for k in keep]))]


def pooled(pairs: list[tuple[dict[int, dict], dict[int, dict]]]) -> dict:
    """One paired record over several ``(a, b)`` runs (seeds kept apart per pair)."""
    a, b = {}, {}
    for i, (x, y) in enumerate(pairs):
        a.update({(i, s): e for s, e in x.items()})
        b.update({(i, s): e for s, e in y.items()})
    keys = sorted(set(a) & set(b))
    index = {k: j for j, k in enumerate(keys)}
    rec = paired({index[k]: a[k] for k in keys}, {index[k]: b[k] for k in keys})
    rec["only_a"] = [list(keys[j]) for j in rec["only_a"]]
    rec["only_b"] = [list(keys[j]) for j in rec["only_b"]]
    return rec


def cycle_breakdown(eps: list[dict]) -> dict:
    """Where the cycles and the rule cost of some episodes went, from their ``per_cycle``
    records: digs that completed (``dig_reason == "success"``), digs that ended otherwise
    (by reason: ``arm_contact``, ``left_terrain``, ...), requests that ran no dig
    (``feasible`` false: no start pose or no plan), and the mean decision (planning) time
    per cycle (s)."""
    cycles = [c for e in eps for c in e.get("per_cycle", [])]
    if not cycles:
        raise ValueError("the episodes have no per_cycle records")
    done = [c for c in cycles if c["feasible"] and c["dig_reason"] == "success"]
    ended: dict[str, list[dict]] = {}
    for c in cycles:
        if c["feasible"] and c["dig_reason"] != "success":
            ended.setdefault(str(c["dig_reason"]), []).append(c)
    cost = lambda cs: float(sum(c["cost"] for c in cs))  # noqa: E731
    return {
        "episodes": len(eps), "cycles": len(cycles), "cost": cost(cycles),
        "digs_done": len(done), "cost_per_done_dig": cost(done) / max(len(done), 1),
        "digs_ended": {k: {"cycles": len(v), "cost": cost(v)} for k, v in sorted(ended.items())},
        "no_dig": sum(not c["feasible"] for c in cycles),
        "decide_s_per_cycle": float(np.mean([c.get("decide_s", np.nan) for c in cycles])),
    }


def cycles_markdown(rows: list[tuple[str, dict]]) -> str:
    """The :func:`cycle_breakdown` table."""
    out = ["| run | episodes | cycles | rule cost | completed digs (cost per dig) "
           "| digs ended otherwise: cycles (cost) | requests with no dig | decision s per cycle |",
           "|---|---:|---:|---:|---|---|---:|---:|"]
    for name, r in rows:
        ended = ", ".join(f"{k} {v['cycles']} ({v['cost']:.2f})" for k, v in r["digs_ended"].items())
        out.append(f"| {name} | {r['episodes']} | {r['cycles']} | {r['cost']:.2f} "
                   f"| {r['digs_done']} ({r['cost_per_done_dig']:.4f}) | {ended or '-'} "
                   f"| {r['no_dig']} | {r['decide_s_per_cycle']:.2f} |")
    return "\n".join(out) + "\n"


def _pct(new: float, old: float) -> str:
    return f"{100.0 * (new - old) / old:+.0f} %" if old else "n/a"


def markdown(rows: list[tuple[str, dict]]) -> str:
    """The comparison table (A minus B; CIs are 95 % bootstrap of the paired mean)."""
    out = ["| comparison | n | success A vs B | mean cycles | d cycles [95 % CI] | fewer / more "
           "| mean total time (s) | d time (s) [95 % CI] | cost per cycle A vs B "
           f"| >= {LONG_CYCLES} cycles A vs B | mean cycles, neither long |",
           "|---|---:|---|---|---:|---|---|---:|---|---|---|"]
    for name, r in rows:
        (ca, cb), (ta, tb) = r["mean_cycles"], r["mean_total_time"]
        out.append(
            f"| {name} | {r['n']} | {r['success'][0]}/{r['n']} vs {r['success'][1]}/{r['n']} "
            f"| {ca:.2f} vs {cb:.2f} ({_pct(ca, cb)}) "
            f"| {r['mean_dcycles']:+.2f} [{r['ci_dcycles'][0]:+.2f}, {r['ci_dcycles'][1]:+.2f}] "
            f"| {r['fewer_cycles']} / {r['more_cycles']} "
            f"| {ta:.1f} vs {tb:.1f} ({_pct(ta, tb)}) "
            f"| {r['mean_dtime']:+.1f} [{r['ci_dtime'][0]:+.1f}, {r['ci_dtime'][1]:+.1f}] "
            f"| {r['cost_per_cycle'][0]:.4f} vs {r['cost_per_cycle'][1]:.4f} "
            f"| {r['long'][0]} vs {r['long'][1]} "
            f"| {r['short_mean_cycles'][0]:.2f} vs {r['short_mean_cycles'][1]:.2f} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.productivity_compare",
                                description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path,
                   help="A_DIR B_DIR: A against B; or A1 B1 A2 B2 ... with --pairs")
    p.add_argument("--pairs", action="store_true",
                   help="the folders are (A, B) pairs; adds a pooled row over the pairs")
    p.add_argument("--json", type=Path, default=None, help="write the records here")
    p.add_argument("--cycles", action="store_true",
                   help="also tabulate where each run's cycles and rule cost went")
    a = p.parse_args(argv)
    try:
        if len(a.runs) < 2 or (a.pairs and len(a.runs) % 2):
            raise ValueError(f"got {len(a.runs)} folders: give A B (or, with --pairs, A1 B1 A2 B2 ...)")
        pairs = [(a.runs[i], a.runs[i + 1]) for i in range(0, len(a.runs), 2)] if a.pairs \
            else [(a.runs[0], b) for b in a.runs[1:]]
        loaded = [(load(x), load(y)) for x, y in pairs]
        rows = [(f"{x.name} vs {y.name}", paired(lx, ly))
                for (x, y), (lx, ly) in zip(pairs, loaded, strict=True)]
        if a.pairs and len(pairs) > 1:
            rows.append((f"pooled ({len(pairs)} pairs)", pooled(loaded)))
        runs: dict[str, dict[int, dict]] = {}  # each folder once, in order
        for (x, y), (lx, ly) in zip(pairs, loaded, strict=True):
            runs.setdefault(str(x), lx)
            runs.setdefault(str(y), ly)
        breakdown = ([(Path(r).name, cycle_breakdown(list(run.values()))) for r, run in runs.items()]
                     if a.cycles else [])
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(markdown(rows))
    if breakdown:
        sys.stdout.write("\n" + cycles_markdown(breakdown))
    if a.json is not None:
        from excav_gym.fileio import write_json_atomic

        rec = {"comparisons": [{"name": n, **r} for n, r in rows]}
        if breakdown:
            rec["cycles"] = [{"run": n, **r} for n, r in breakdown]
        write_json_atomic(a.json, rec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
