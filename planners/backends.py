"""The ``--backend process|ray`` and ``--ray-address HOST:PORT`` options of the planner
sweeps (``python -m planners reproduce|compare``, ``benchmarks/planner_bench.py``).

Argparse only, so ``python -m planners --help`` stays light; the values are checked when a
command runs (:func:`excav_gym.parallel.check_backend`: one line for an unknown backend,
ray missing, or an address where no cluster answers).
"""

from __future__ import annotations

import argparse


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """``--backend`` (default ``process``) and ``--ray-address``."""
    p.add_argument("--backend", default="process",
                   help="where the work runs: process (default; this machine's process pool) "
                        "or ray (Ray actors; pip install -e '.[ray]')")
    p.add_argument("--ray-address", default=None,
                   help="HOST:PORT of a running Ray cluster for --backend ray "
                        "(default: a local Ray on this machine)")


def add_sweep_arguments(p: argparse.ArgumentParser, resume_help: str) -> None:
    """What every planner sweep takes: ``--workers``, ``--resume`` (``resume_help``: what
    it reuses), ``--no-progress`` and the backend options."""
    p.add_argument("--workers", type=int, default=2, help="processes (1 = in-process)")
    p.add_argument("--resume", action="store_true", help=resume_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(p)


def check_backend_arguments(args: argparse.Namespace) -> None:
    """A one-line ``ValueError`` for a bad ``--backend`` / ``--ray-address`` (and
    ``--workers`` < 1, where the command has it)."""
    from excav_gym.parallel import check_backend

    workers = getattr(args, "workers", 1)
    if workers < 1:
        raise ValueError(f"--workers {workers} is invalid: it must be >= 1")
    check_backend(args.backend, args.ray_address)
