"""Record (or compare) the golden behaviour of the planner and the environment.

``python tests/golden/record.py`` rewrites ``tests/golden/golden.json``: a handful of plans
(every method, length objective, flat and slope terrain) and seeded episodes of
``ExcavGym/UR5Dig-v0`` (random actions and one planner-expert episode per terrain kind).
``tests/test_golden.py`` recomputes the same cases and compares. Re-record only for an
intended change of behaviour, and say so in the commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("golden.json")

PLAN_CASES: tuple[dict, ...] = (
    {"method": "one-stage", "terrain": "flat:0.0", "start_x": 0.7, "kbf": (2.0, 2.5),
     "objective": "length", "n_starts": 2},
    {"method": "one-stage", "terrain": "slope:-0.05:8", "start_x": 0.75, "kbf": (1.5, 2.0),
     "objective": "length", "n_starts": 2},
    {"method": "two-stage", "terrain": "flat:0.0", "start_x": 0.7, "kbf": (2.0, 2.5),
     "objective": "time", "n_starts": 2},
    {"method": "three-phase", "terrain": "flat:0.0", "start_x": 0.7, "kbf": (2.0, 2.5),
     "objective": "length", "n_starts": 1},
)
EPISODE_CASES: tuple[dict, ...] = (
    {"terrain": "flat", "seed": 0, "policy": "random", "steps": 40},
    {"terrain": "slope", "seed": 1, "policy": "random", "steps": 40},
    {"terrain": "random", "seed": 2, "policy": "random", "steps": 40},
    {"terrain": "flat", "seed": 3, "policy": "expert", "steps": 150},
    {"terrain": "slope", "seed": 4, "policy": "expert", "steps": 150},
)


def plan_case(case: dict) -> dict:
    """The plan of one case, reduced to the numbers a refactor must not change; solved with
    one BLAS thread (SLSQP carries the summation order of 1 vs 2 threads into a plan's
    duration at ~3e-3: the plans were re-recorded so, 2026-12-17, unchanged otherwise)."""
    from planners.methods import get_method
    from planners.request import PlanRequest
    from planners.threads import solver_threads

    req = PlanRequest.from_spec(
        case["terrain"], start_x=case["start_x"], kbf=tuple(case["kbf"]),
        objective=case["objective"], n_starts=case["n_starts"], seed=0,
    )
    with solver_threads(1):
        res = get_method(case["method"])(req).to_dict()
    q = np.asarray(res["samples"]["q"], dtype=float)
    return {
        "status": res["status"],
        "kbf": res["kbf"],
        "duration": res["duration"],
        "joint_length": res["joint_length"],
        "max_violation": res["max_violation"],
        "knots_t": res["knots"]["t"],
        "knots_q": res["knots"]["q"],
        "samples_q_every_20": q[::20].tolist(),
    }


def _info_numbers(info: dict) -> dict:
    out = {}
    for k, v in sorted(info.items()):
        if isinstance(v, bool | np.bool_):
            out[k] = bool(v)
        elif isinstance(v, int | float | np.integer | np.floating):
            out[k] = float(v)
        elif isinstance(v, str):
            out[k] = v
    return out


def episode_case(case: dict) -> dict:
    """Observations, rewards and infos of one seeded episode."""
    import gymnasium as gym

    import excav_gym  # noqa: F401

    env = gym.make("ExcavGym/UR5Dig-v0", terrain=case["terrain"])
    obs, info = env.reset(seed=case["seed"])
    rec = {"obs": [obs.tolist()], "rewards": [], "infos": [_info_numbers(info)]}
    if case["policy"] == "expert":
        from agents.expert import PlannerExpert

        agent = PlannerExpert(env)
        act = lambda o, first: agent.act(o, new_episode=first)  # noqa: E731
    else:
        rng = np.random.default_rng(case["seed"])
        act = lambda o, first: rng.uniform(-1, 1, 4).astype(np.float32)  # noqa: E731
    first = True
    for _ in range(case["steps"]):
        a = act(obs, first)
        first = False
        obs, r, term, trunc, info = env.step(a)
        rec["obs"].append(obs.tolist())
        rec["rewards"].append(float(r))
        rec["infos"].append(_info_numbers(info))
        if term or trunc:
            break
    env.close()
    return rec


def record() -> dict:
    return {
        "plans": [{"case": c, "result": plan_case(c)} for c in PLAN_CASES],
        "episodes": [{"case": c, "result": episode_case(c)} for c in EPISODE_CASES],
    }


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    data = record()
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {GOLDEN}")
