"""``python -m planners compare``: its options and its entry point.

Imports nothing but :mod:`argparse` until it runs (the top-level ``--help`` stays fast).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planners.backends import add_sweep_arguments, check_backend_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``compare`` sub-command's options."""
    p.add_argument("--table", type=int, choices=(1, 2), required=True,
                   help="1: length, three-phase vs one-stage; 2: time, two-stage vs one-stage")
    p.add_argument("--starts", type=int, default=5,
                   help="initial trajectories per condition (default 5)")
    p.add_argument("--out", default="results/compare", help="results folder")
    p.add_argument("--figure", default=None,
                   help="condition to draw (NAME like x0.8_z0_k3, or X,Z,K); default x0.8_z0_k3")
    p.add_argument("--conditions", default=None,
                   help="conditions to run, separated by ';' or spaces (default: all 12)")
    p.add_argument("--seed", type=int, default=0, help="first seed of the initial trajectories")
    p.add_argument("--kbf-width", type=float, default=0.25, help="K_bf range is (K, K + width)")
    p.add_argument("--vmax", type=float, default=None, help="joint velocity cap (rad/s)")
    p.add_argument("--three-phase-grid", default="default", help="default | wide | small")
    add_sweep_arguments(p, "reuse finished condition files of an identical configuration")


def run_from_args(args: argparse.Namespace) -> int:
    """Entry point of ``python -m planners compare`` (``ValueError`` on bad input)."""
    from planners.compare.conditions import CompareConfig, parse_condition
    from planners.compare.markdown import markdown
    from planners.compare.run import compare

    check_backend_arguments(args)
    cfg = CompareConfig(table=args.table, starts=args.starts, seed=args.seed,
                        kbf_width=args.kbf_width, vmax=args.vmax,
                        three_phase_grid=args.three_phase_grid)
    conds = None
    if args.conditions:
        conds = [parse_condition(t) for t in args.conditions.replace(";", " ").split()]
    fig = parse_condition(args.figure) if args.figure else None
    if fig is not None and conds is not None and fig not in conds:
        conds.append(fig)
    data = compare(cfg, args.out, conds, args.workers, fig, args.resume, not args.no_progress,
                   args.backend, args.ray_address)
    print(markdown(cfg.table, cfg, data["conditions"], data["summary"]))
    print(f"written: {Path(args.out) / f'table{cfg.table}.json'}, "
          f"{Path(args.out) / f'table{cfg.table}.md'}"
          + (f", {data['figure']}" if data.get("figure") else ""))
    return 0
