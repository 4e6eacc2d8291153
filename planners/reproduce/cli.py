"""``python -m planners reproduce``: its options and its entry point (argparse only until
it runs, so ``python -m planners --help`` stays fast)."""

from __future__ import annotations

import argparse

from planners.backends import add_sweep_arguments, check_backend_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true",
                   help="a small subset (about a minute on two cores; CI)")
    p.add_argument("--out", default="docs/results/paper", help="results folder")
    p.add_argument("--parts", default=None,
                   help="comma-separated subset of table1,table2,narrow,sensitivity,kbf (default all)")
    p.add_argument("--conditions", default=None,
                   help="Table I/II conditions, comma-separated names like x0.8_z0_k3 (default all 12)")
    p.add_argument("--starts", type=int, default=None, help="Table II starts per method (default 5)")
    p.add_argument("--narrow-starts", type=int, default=None,
                   help="starts of the narrow-band run (default: --starts)")
    p.add_argument("--narrow-methods", default=None,
                   help="methods of the narrow-band run, comma-separated (default: all four)")
    p.add_argument("--kbf-plan-starts", type=int, default=None,
                   help="planner multi-starts per V-A trial (default 4)")
    p.add_argument("--trials", type=int, default=None,
                   help="Section V-A trials per K_bf level (default 20)")
    p.add_argument("--kbf-levels", default=None, help="V-A K_bf levels, e.g. 1,1.5,2,2.5,3,3.5")
    p.add_argument("--seed", type=int, default=0)
    add_sweep_arguments(p, "reuse finished tasks (DIR/parts) of an identical configuration")


def run_from_args(args: argparse.Namespace) -> int:
    from planners.reproduce.config import ReproduceConfig
    from planners.reproduce.run import reproduce

    check_backend_arguments(args)
    kw = {}
    if args.parts:
        kw["parts"] = tuple(p.strip() for p in args.parts.split(",") if p.strip())
    if args.conditions:
        kw["conditions"] = tuple(c.strip() for c in args.conditions.split(",") if c.strip())
    if args.starts is not None:
        kw["t2_starts"] = args.starts
    if args.narrow_starts is not None:
        kw["narrow_starts"] = args.narrow_starts
    if args.narrow_methods:
        kw["narrow_methods"] = tuple(m.strip() for m in args.narrow_methods.split(",") if m.strip())
    if args.kbf_plan_starts is not None:
        kw["kbf_plan_starts"] = args.kbf_plan_starts
    if args.trials is not None:
        kw["kbf_trials"] = args.trials
    if args.kbf_levels:
        try:
            kw["kbf_levels"] = tuple(float(v) for v in args.kbf_levels.split(","))
        except ValueError:
            raise ValueError(f"--kbf-levels {args.kbf_levels!r} is invalid: numbers separated by ','") from None
    kw["seed"] = args.seed
    cfg = ReproduceConfig.quick_config(**kw) if args.quick else ReproduceConfig(**kw)
    written = reproduce(cfg, args.out, args.workers, args.resume, not args.no_progress,
                        args.backend, args.ray_address)
    print((open(f"{args.out}/README.md").read()).rstrip())
    print(f"wall time {written['wall_time_s']:.0f} s; written under {args.out}/")
    return 0
