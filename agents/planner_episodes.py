"""The planner's episodes reused from earlier evaluations (the planner is deterministic
per task): reading them from ``results.json`` files, checking that they are the same
tasks, and the ``--task-seeds`` list of a planner-only evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def planner_paths(spec) -> list[Path]:
    """``--planner-from``'s value: one path or several, comma-separated (or a list)."""
    if isinstance(spec, str | Path):
        spec = [p for p in str(spec).split(",") if p]
    return [Path(p) for p in spec]


def planner_episodes_from(paths, kinds, episodes: int, seed: int) -> list[dict]:
    """The planner's episodes on tasks ``seed .. seed + episodes - 1`` of every kind, taken
    from earlier evaluations' ``results.json`` (the planner is deterministic per task:
    rerunning it gives the same episodes). ``paths``: one file or several (comma-separated
    or a list); a task in a later file replaces the earlier one (e.g. a rerun of the tasks
    whose draw changed). A one-line error if any task is missing."""
    by: dict = {}
    for path in planner_paths(paths):
        try:
            got = json.loads(path.read_text())["episodes"]["planner"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{path}: no planner episodes in it ({err})") from None
        by.update({(e["terrain"], int(e["seed"])): e for e in got})
    out = []
    for k in kinds:
        for i in range(seed, seed + episodes):
            if (k, i) not in by:
                raise ValueError(f"{', '.join(map(str, planner_paths(paths)))} has no planner "
                                 f"episode for terrain {k!r} task seed {i}: evaluate the "
                                 "planner with the same --episodes")
            out.append(by[(k, i)])
    return out


def check_same_tasks(taken: list[dict], episodes: dict) -> int:
    """Raise ``ValueError`` when a taken planner episode started elsewhere than this run's
    episodes of the same ``(terrain, seed)`` (the task draw changed since); returns how
    many taken episodes carry no start (``q0``) to compare (files from before it was kept)."""
    start = {(e["terrain"], int(e["seed"])): e["q0"] for eps in episodes.values()
             for e in eps if "q0" in e}
    unchecked = 0
    for e in taken:
        key = (e["terrain"], int(e["seed"]))
        if "q0" not in e:
            unchecked += 1
        elif key in start and not np.allclose(e["q0"], start[key], atol=1e-5):
            raise ValueError(f"the planner episode of terrain {key[0]!r} task seed {key[1]} "
                             f"started at q0={e['q0']}, this run's at q0={start[key]}: the "
                             "task draw changed; rerun the planner on it (--planner "
                             "--task-seeds) and pass that file after the old one")
    return unchecked


def task_seeds(spec: str) -> list[int]:
    """``--task-seeds`` ``"100008,100019"`` -> ``[100008, 100019]`` (integers >= 0)."""
    try:
        seeds = [int(x) for x in spec.split(",") if x.strip()]
    except ValueError:
        seeds = []
    if not seeds or any(x < 0 for x in seeds):
        raise ValueError(f"--task-seeds={spec!r} is invalid: comma-separated integers >= 0")
    return seeds
