"""One parallel map, on this machine's process pool or on Ray: the one module importing ray.

:func:`open_pool` picks a backend from :data:`BACKENDS` (``process``, the default, needs
nothing beyond the standard library; ``ray`` needs the optional extra ``[ray]``). Every
pool is a context manager built from ``(workers, init, init_args, fn)``: each worker
calls ``init(*init_args)`` once (one env and expert per worker, say) and then ``fn(x)``
for the items it is given. :meth:`Pool.imap` yields ``(index, fn(items[index]))`` in
completion order, each worker taking the next item as soon as it is free (longest-first
lists stay balanced), :meth:`Pool.map` only the results. The work is the same on both
backends, so the results are too (only wall times differ).

* ``process``: a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers``
  processes (``workers <= 1``: in this process, no pool).
* ``ray``: ``workers`` Ray actors (one CPU each). With ``address`` (``HOST:PORT`` of a
  cluster started by ``ray start --head --port=PORT``) it connects to that cluster;
  without, it starts a local Ray on this machine with ``workers`` CPUs and shuts it down
  afterwards. Workers get one BLAS/OpenMP thread and this repository on ``PYTHONPATH``;
  paths handed to them should be absolute (a worker's directory is Ray's choice), and
  files they write land on the node that runs them (one node, or a shared file system).

Used by demonstration collection (:func:`agents.demos.collect`), the planner sweeps
(``python -m planners reproduce|compare``, ``benchmarks/planner_bench.py``) and
multi-seed training (``python -m agents.seeds``), each with ``--backend process|ray``
and ``--ray-address HOST:PORT``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import re
import socket
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

MISSING = ("--backend ray needs the package ray: pip install 'ray[default]' "
           "(or pip install -e '.[ray]')")
ROOT = Path(__file__).resolve().parents[1]
THREAD_VARS = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
"""One BLAS/OpenMP thread per worker (a user's own setting wins in the process pool)."""
_ADDRESS = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>[0-9]{1,5})$")
CONNECT_TIMEOUT_S = 5.0
"""How long a ``--ray-address`` may take to accept a connection before it is reported."""


def _ray():
    try:
        import ray
    except ImportError:
        raise ValueError(MISSING) from None
    return ray


def check_address(address: str) -> tuple[str, int]:
    """``HOST:PORT`` -> ``(host, port)`` when something listens there; else a one-line
    ``ValueError`` naming the address (Ray itself would retry for minutes)."""
    m = _ADDRESS.match(str(address).strip())
    if m is None or not 0 < int(m["port"]) < 65536:
        raise ValueError(f"--ray-address {address!r} is invalid: HOST:PORT of a running Ray "
                         "cluster (ray start --head --port=PORT)")
    host, port = m["host"].strip("[]"), int(m["port"])
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        raise ValueError(f"--ray-address {address}: no Ray cluster answers there "
                         f"({type(err).__name__}: {err.strerror or err})") from None
    return host, port


def check_backend(backend: str, address: str | None = None) -> None:
    """A one-line ``ValueError`` for an unknown backend, ray missing, an address without
    ``--backend ray``, or an address where nothing listens."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r} is invalid; allowed: {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    if backend == "ray":
        _ray()
        if address is not None:
            check_address(address)


class Pool:
    """``workers`` workers, each set up by ``init(*init_args)``, computing ``fn(item)``."""

    def __init__(self, workers: int, init: Callable | None, init_args: tuple, fn: Callable,
                 address: str | None = None, context: str | None = None):
        self.workers, self.address, self.context = max(int(workers), 1), address, context
        self.init, self.init_args, self.fn = init, tuple(init_args), fn

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def imap(self, items: Iterable) -> Iterator[tuple[int, Any]]:
        """``(index, fn(item))`` for every item, in completion order."""
        raise NotImplementedError

    def map(self, items: Iterable) -> Iterator:
        """``fn(item)`` for every item, in completion order."""
        return (r for _, r in self.imap(items))


class ProcessPool(Pool):
    """This machine's process pool (``context``: a multiprocessing start method, e.g.
    ``spawn``; default the platform's); ``workers == 1``: in this process."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        if self.address is not None:
            raise ValueError("--ray-address needs --backend ray")
        self.pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessPool:
        if self.workers <= 1:
            if self.init is not None:
                self.init(*self.init_args)
            return self
        # inherited by the workers; a user's EXCAV_SOLVER_THREADS (planners.threads) wins
        for k, v in THREAD_VARS.items() if "EXCAV_SOLVER_THREADS" not in os.environ else ():
            os.environ.setdefault(k, v)
        ctx = mp.get_context(self.context) if self.context else None
        self.pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=self.init,
                                        initargs=self.init_args)
        return self

    def imap(self, items: Iterable) -> Iterator[tuple[int, Any]]:
        if self.pool is None:
            for i, x in enumerate(items):
                yield i, self.fn(x)
            return
        futs = {self.pool.submit(self.fn, x): i for i, x in enumerate(items)}
        for f in as_completed(futs):
            yield futs[f], f.result()

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


class _Worker:
    def __init__(self, init: Callable | None, init_args: tuple, fn: Callable):
        if init is not None:
            init(*init_args)
        self.fn = fn

    def run(self, x):
        return self.fn(x)


class RayPool(Pool):
    """``workers`` Ray actors: on the cluster at ``address``, else on a local Ray
    (``context`` is ignored)."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.ray = _ray()
        self.actors: list = []
        self.started = False

    def __enter__(self) -> RayPool:
        ray = self.ray
        env_vars = {**THREAD_VARS, "PYTHONPATH": os.pathsep.join(
            p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
        kw = {"runtime_env": {"env_vars": env_vars}, "log_to_driver": False,
              "logging_level": "ERROR", "configure_logging": True}
        if not ray.is_initialized():
            if self.address:
                check_address(self.address)
                try:
                    ray.init(address=self.address, **kw)
                except Exception as err:  # noqa: BLE001 -- reported as one line
                    msg = str(err).strip().splitlines()[0] if str(err).strip() else ""
                    raise ValueError(f"--ray-address {self.address}: cannot connect to Ray "
                                     f"({type(err).__name__}: {msg})") from None
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, **kw)
            self.started = True
        actor = ray.remote(num_cpus=1)(_Worker)
        self.actors = [actor.remote(self.init, self.init_args, self.fn)
                       for _ in range(self.workers)]
        return self

    def imap(self, items: Iterable) -> Iterator[tuple[int, Any]]:
        ray = self.ray
        todo = iter(enumerate(items))
        pending: dict = {}  # object ref -> (index, actor)

        def give(actor) -> None:
            nxt = next(todo, None)
            if nxt is not None:
                pending[actor.run.remote(nxt[1])] = (nxt[0], actor)

        for a in self.actors:
            give(a)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            i, actor = pending.pop(done[0])
            result = ray.get(done[0])
            give(actor)  # the actor takes the next item before this result is handled
            yield i, result

    def __exit__(self, *exc) -> None:
        for a in self.actors:
            self.ray.kill(a)
        self.actors = []
        if self.started:
            self.ray.shutdown()
            self.started = False


BACKENDS: dict[str, type[Pool]] = {"process": ProcessPool, "ray": RayPool}
"""Where parallel work runs: this machine's process pool (default) or Ray."""


def open_pool(backend: str, workers: int, fn: Callable, init: Callable | None = None,
              init_args: tuple = (), address: str | None = None,
              context: str | None = None) -> Pool:
    """The pool of ``backend`` (checked by :func:`check_backend`); use it with ``with``."""
    check_backend(backend, address)
    return BACKENDS[backend](workers, init, init_args, fn, address=address, context=context)


__all__ = ["BACKENDS", "MISSING", "Pool", "ProcessPool", "RayPool", "check_address",
           "check_backend", "open_pool"]
