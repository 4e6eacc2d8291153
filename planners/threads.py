"""BLAS/OpenMP threads of a solving process: one by default, ``EXCAV_SOLVER_THREADS`` to change.

The planner's matrices are small (hundreds of rows by ~40 columns): extra BLAS threads
only contend with other processes (demonstration workers, a second planner) and made
the same solve 3-4x slower on a busy machine. Every process that solves (the command
line, the expert, demonstration workers) wraps its solves in :func:`solver_threads`.
``threadpoolctl`` is imported only when a limit is first applied (``--help`` stays light),
and the process's thread pools are scanned once, then limited per solve.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from collections.abc import Iterator

ENV_VAR = "EXCAV_SOLVER_THREADS"
"""Threads for solves: a positive integer, or ``0`` / ``all`` for no limit (default 1)."""
DEFAULT_THREADS = 1
_NO_LIMIT = ("0", "all", "none", "")


def parse_threads(text: str | int | None) -> int | None:
    """``None``/``"1"``/``4`` -> a thread count; ``0``/``"all"``/``"none"`` -> ``None`` (no limit).

    ``None`` (not given) reads :data:`ENV_VAR`, default :data:`DEFAULT_THREADS`.
    """
    if text is None:
        text = os.environ.get(ENV_VAR)
        if text is None:
            return DEFAULT_THREADS
    t = str(text).strip().lower()
    if t in _NO_LIMIT:
        return None
    try:
        n = int(t)
    except ValueError:
        n = -1
    if n < 0:
        raise ValueError(f"solver threads {text!r} is invalid: a number >= 1, or 0/all for no limit")
    return n or None


@contextlib.contextmanager
def solver_threads(threads: str | int | None = None) -> Iterator[None]:
    """Limit BLAS/OpenMP thread pools to ``threads`` (see :func:`parse_threads`) inside."""
    n = parse_threads(threads)
    if n is None:
        yield
        return
    with _controller(tuple(m in sys.modules for m in _RESCAN_AFTER)).limit(limits=n):
        yield


_RESCAN_AFTER = ("casadi", "torch")
"""Packages with their own thread pools, loaded lazily: the pools are rescanned once loaded."""


@functools.cache
def _controller(_loaded: tuple[bool, ...]):
    """The process's thread pools, scanned once per ``_loaded`` (numpy's and SciPy's BLAS
    loaded first)."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()
