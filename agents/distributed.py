"""Work beyond one machine's process pool: the agents' names for :mod:`excav_gym.parallel`.

The backend-neutral pool (process pool or Ray actors, optional extra ``[ray]``) lives in
:mod:`excav_gym.parallel`, where the planners can use it too (``planners`` never imports
``agents``); this module re-exports its names for :func:`agents.demos.collect`
(``train.py --backend ray``) and :mod:`agents.seeds` (``python -m agents.seeds``).
"""

from __future__ import annotations

from excav_gym.parallel import (
    BACKENDS,
    MISSING,
    ROOT,
    Pool,
    ProcessPool,
    RayPool,
    check_address,
    check_backend,
    open_pool,
)

__all__ = ["BACKENDS", "MISSING", "ROOT", "Pool", "ProcessPool", "RayPool", "check_address",
           "check_backend", "open_pool"]
