"""``python -m planners plan ...``: the planner command line (DESIGN section 3).

Exit codes: 0 a plan satisfying every constraint was found, 3 none was found (the JSON
is still written, with the reason), 2 a bad request (one line on stderr, no traceback).
Only the sub-command that runs imports its machinery (``--help`` imports no planner).
"""

from __future__ import annotations

import argparse
import sys

from planners.compare.cli import add_arguments as add_compare_arguments
from planners.methods import METHODS, MethodUnavailable, get_method
from planners.objectives import OBJECTIVES
from planners.reproduce.cli import add_arguments as add_reproduce_arguments
from planners.threads import ENV_VAR

EXIT_OK, EXIT_BAD_REQUEST, EXIT_NOT_FOUND = 0, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(EXIT_BAD_REQUEST)


def _kbf(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--kbf {text!r} is invalid: expected LO,HI numbers") from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise argparse.ArgumentTypeError(f"--kbf {text!r} is invalid: expected LO,HI")
    return vals[0], vals[1]


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m planners", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    plan = sub.add_parser("plan", help="plan one excavation trajectory")
    plan.add_argument("--terrain", required=True, help="flat:Z | slope:Z:DEG | random:SEED | FILE.npz")
    plan.add_argument("--start-x", type=float, required=True, help="entry point x (m)")
    plan.add_argument("--kbf", type=_kbf, required=True, help="fill factor range LO,HI")
    plan.add_argument("--objective", required=True, help=f"one of {', '.join(OBJECTIVES)}")
    plan.add_argument("--method", default="one-stage", help=f"one of {', '.join(METHODS)}")
    plan.add_argument("--vmax", type=float, default=None, help="joint velocity cap (rad/s)")
    plan.add_argument("--finish-time", type=float, default=None, help="fixed total time (s)")
    plan.add_argument("--seed", type=int, default=0)
    plan.add_argument("--solver", default="slsqp",
                      help="one-stage NLP backend: slsqp (default) | ipopt (CasADi, experimental)")
    plan.add_argument("--box", default=None,
                      help="SLSQP trust region: moving | restart (default: the objective's own, "
                           "moving for time)")
    plan.add_argument("--waypoints", type=int, default=None, help="number of segments n")
    plan.add_argument("--starts", type=int, default=None, help="maximum multi-starts")
    plan.add_argument("--threads", default=None,
                      help=f"BLAS/OpenMP threads for the solve (default ${ENV_VAR} or 1; 0: no limit)")
    plan.add_argument("--out", required=True, help="PLAN.json to write")
    plan.add_argument("--plot", default=None, help="draw the plan into this PNG")
    compare = sub.add_parser("compare", help="reproduce the paper's Table I or II")
    add_compare_arguments(compare)
    reproduce = sub.add_parser(
        "reproduce", help="the paper's experiments like for like: fair Tables I/II with "
        "ablations, rule-cone sensitivity, K_bf vs excavated soil (Section V-A)")
    add_reproduce_arguments(reproduce)
    return p


def run_plan(args: argparse.Namespace) -> int:
    from planners.request import PlanRequest
    from planners.threads import parse_threads, solver_threads

    threads = parse_threads(args.threads)  # a bad value is a bad request, before any solve
    if args.objective not in OBJECTIVES:
        raise ValueError(
            f"--objective {args.objective!r} is unknown; allowed: {', '.join(OBJECTIVES)}"
        )
    if args.method not in METHODS:
        raise ValueError(f"--method {args.method!r} is unknown; allowed: {', '.join(sorted(METHODS))}")
    kw = {}
    if args.waypoints is not None:
        kw["n_segments"] = args.waypoints
    if args.starts is not None:
        kw["n_starts"] = args.starts
    if args.box is not None:
        kw["box"] = args.box
    req = PlanRequest.from_spec(
        args.terrain, start_x=args.start_x, kbf=args.kbf, objective=args.objective,
        vmax=args.vmax, finish_time=args.finish_time, seed=args.seed, solver=args.solver, **kw,
    )
    planner = get_method(args.method)
    with solver_threads(threads if threads is not None else 0):
        result = planner(req)
    result.write_json(args.out)
    if args.plot:
        from planners.plotting import plot_plan

        plot_plan(result, req, args.plot)
    print(f"{result.status}: {result.message} -> {args.out}")
    return EXIT_OK if result.success else EXIT_NOT_FOUND


def run_compare(args: argparse.Namespace) -> int:
    from planners.compare.cli import run_from_args

    return run_from_args(args)


def run_reproduce(args: argparse.Namespace) -> int:
    from planners.reproduce.cli import run_from_args

    return run_from_args(args)


COMMANDS = {"plan": run_plan, "compare": run_compare, "reproduce": run_reproduce}
"""Sub-command -> its runner."""


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except (ValueError, OSError, MethodUnavailable) as err:
        # bad request, unwritable --out/--plot, or a method whose dependency is missing
        sys.stderr.write(f"error: {err}\n")
        return EXIT_BAD_REQUEST
