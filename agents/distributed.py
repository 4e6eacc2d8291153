"""Work beyond one machine's process pool: Ray actors (optional extra ``[ray]``).

:class:`RayPool` runs ``workers`` Ray actors, each built once by ``init(*init_args)`` (one
env and expert per actor, as a process-pool worker is) and then calling ``fn(x)`` for
the items it is given; :meth:`RayPool.map` yields the results as they complete. With
``address`` it connects to a running cluster (``ray start --head`` ... then
``--ray-address HOST:PORT``); without, it starts a local Ray on this machine with
``workers`` CPUs and shuts it down afterwards. Used by
:func:`agents.demos.collect` (``backend="ray"``, ``train.py --backend ray``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

BACKENDS = ("process", "ray")
"""Where parallel work runs: this machine's process pool (default) or Ray."""
MISSING = ("--backend ray needs the package ray: pip install 'ray[default]' "
           "(or pip install -e '.[ray]')")
ROOT = Path(__file__).resolve().parents[1]
_THREADS = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def _ray():
    try:
        import ray
    except ImportError:
        raise ValueError(MISSING) from None
    return ray


class _Worker:
    def __init__(self, init: Callable, init_args: tuple, fn: Callable):
        init(*init_args)
        self.fn = fn

    def run(self, x):
        return self.fn(x)


class RayPool:
    def __init__(self, workers: int, init: Callable, init_args: tuple, fn: Callable,
                 address: str | None = None):
        self.ray = _ray()
        self.workers, self.address = int(workers), address
        self.init, self.init_args, self.fn = init, init_args, fn
        self.actors: list = []
        self.started = False

    def __enter__(self) -> RayPool:
        ray = self.ray
        env_vars = {**_THREADS, "PYTHONPATH": os.pathsep.join(
            p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
        kw = {"runtime_env": {"env_vars": env_vars}, "log_to_driver": False,
              "logging_level": "ERROR", "configure_logging": True}
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, **kw)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, **kw)
            self.started = True
        actor = ray.remote(num_cpus=1)(_Worker)
        self.actors = [actor.remote(self.init, self.init_args, self.fn)
                       for _ in range(self.workers)]
        return self

    def map(self, items: Iterable) -> Iterator:
        """``fn(item)`` for every item (round-robin over the actors), in completion order."""
        ray = self.ray
        pending = [self.actors[i % len(self.actors)].run.remote(x)
                   for i, x in enumerate(items)]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])

    def __exit__(self, *exc) -> None:
        for a in self.actors:
            self.ray.kill(a)
        self.actors = []
        if self.started:
            self.ray.shutdown()
