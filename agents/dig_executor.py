"""Who executes a trench cycle's dig (issue 14, the learned executor).

The default executor is the planner expert (:class:`agents.expert.PlannerExpert`: plan the
dig with the one-stage planner, then track it). :class:`PolicyExecutor` digs with a policy
trained in ``ExcavGym/UR5Dig-v0`` instead (the default job's run folder: its
``final_model.zip`` through the numpy copy of its network), so a cycle costs a network
evaluation per step instead of a planner solve; the inner dig env is the same
``UR5DigEnv`` with the same observation, so the policy sees what it was trained on.

``python -m agents.productivity --executor RUN_DIR`` uses it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

MODELS = ("final_model.zip", "warmstart_model.zip")
"""Which model of a dig run folder acts (``--executor RUN_DIR[:warmstart_model.zip]``)."""


class PolicyExecutor:
    """A learned dig policy with the expert's executor interface (``act``, ``phase``,
    ``plan_time_s``: here the time spent in the network, s). It never refuses a dig."""

    phase = "dig"

    def __init__(self, act_fn: Callable[[np.ndarray], np.ndarray], name: str = "policy") -> None:
        self.act_fn, self.name = act_fn, name
        self.plan_time_s = 0.0

    def act(self, obs: np.ndarray, new_episode: bool = False) -> np.ndarray:  # noqa: ARG002
        t0 = time.perf_counter()
        a = self.act_fn(obs)
        self.plan_time_s += time.perf_counter() - t0
        return a


def load_executor(spec: str | None) -> PolicyExecutor | None:
    """``None``/``"planner"`` -> ``None`` (the env's planner expert); ``RUN_DIR`` or
    ``RUN_DIR:MODEL.zip`` (a ``python train.py`` dig run) -> a :class:`PolicyExecutor`.
    ``ValueError`` (one line) for anything else."""
    if spec is None or spec == "planner":
        return None
    path, _, model_name = str(spec).partition(":")
    model_name = model_name or MODELS[0]
    run = Path(path)
    if model_name not in MODELS:
        raise ValueError(f"--executor {spec!r}: model {model_name!r} is unknown; allowed: "
                         f"{', '.join(MODELS)}")
    if not (run / "config.yaml").is_file():
        raise ValueError(f"--executor {spec!r} is not 'planner' or a dig run folder "
                         "(no config.yaml)")
    from agents.algos import load_model
    from agents.config import load
    from agents.inference import NumpyPolicy

    try:
        cfg = load(run / "config.yaml")
    except ValueError as err:
        raise ValueError(f"--executor {spec!r}: not a dig run ({err})") from None
    if cfg.warmstart == "residual":
        raise ValueError(f"--executor {spec!r}: a residual policy needs the expert; "
                         "use a run with another warm start")
    file = run / model_name
    if not file.is_file():
        raise ValueError(f"--executor {spec!r}: {file} does not exist")
    model = load_model(cfg.algo, file)
    return PolicyExecutor(NumpyPolicy.from_model(model), name=f"{run.name}/{model_name}")
