"""Rule cost of one run's policy with and without Gaussian action noise (a check, not a timing).

Usage (from the repository root)::

    python benchmarks/noise_cost.py --run RUN_DIR [--terrains flat,slope] [--episodes 10]
        [--noise 0,0.02] [--correlation 1] [--seed 200000] [--out FILE.json]

Each noise level ``std`` rolls out the run folder's ``final_model.zip`` deterministically
with ``N(0, std^2)`` added to every action (then clipped to [-1, 1]), as TD3's exploration
(``td3_noise``) does during training, on ``--episodes`` seeded tasks per terrain kind (the
same tasks for every level; noise seed 0 per level). Reports the mean episode cost and
its rule-4 part: the rule cost an off-policy learner sees on its own training episodes,
which is what a Lagrange multiplier updated from them is driven by. ``--correlation T``
(control steps, default 1: white noise as TD3's): first-order autoregressive noise
``n <- e n + sqrt(1 - e^2) std eps``, ``e = exp(-1/T)``, of the same stationary std (the
discrete Ornstein-Uhlenbeck process), drawn anew each episode. Prints a table; writes
JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))


def run(run_dir: Path, kinds: list[str], noises: list[float], episodes: int,
        seed: int, correlation: float = 1.0) -> list[dict]:
    """One row per (kind, noise level): mean episode cost, rule 4, success, episodes."""
    from agents.algos import load_model
    from agents.config import load
    from agents.envs import EnvFactory
    from agents.policy_agent import PolicyAgent
    from agents.rollout import rollout

    cfg = load(run_dir / "config.yaml")
    model = load_model(cfg.algo, run_dir / "final_model.zip")
    rows, keep = [], math.exp(-1.0 / correlation)
    for kind in kinds:
        env = EnvFactory((kind,), None, None, env=cfg.env)()
        policy = PolicyAgent(model, env, "policy")
        for std in noises:
            rng = np.random.default_rng(0)
            state = {"n": None}

            def act(obs, first, std=std, rng=rng, policy=policy, state=state):
                a = policy.act(obs, first)
                eps = std * rng.standard_normal(a.shape)
                n = state["n"]
                n = eps if first or n is None else keep * n + math.sqrt(1 - keep**2) * eps
                state["n"] = n
                return np.clip(a + n, -1.0, 1.0).astype(np.float32)

            cost, rule4, ok = [], [], []
            for i in range(episodes):
                ep = rollout(env, act, seed=seed + i, keep_infos=True)
                cost.append(ep.info_sum("cost"))
                rule4.append(ep.info_sum("cost_rule4"))
                ok.append(bool(ep.final_info["is_success"]))
            rows.append({"terrain": kind, "noise": std, "correlation": correlation,
                         "episodes": episodes,
                         "cost": float(np.mean(cost)), "cost_rule4": float(np.mean(rule4)),
                         "success": float(np.mean(ok)), "episode_costs": cost})
        env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", type=Path, required=True, help="a train.py run folder")
    p.add_argument("--terrains", default="flat,slope")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--noise", default="0,0.02", help="comma list of action-noise stds (>= 0)")
    p.add_argument("--correlation", type=float, default=1.0,
                   help="noise correlation time in control steps (1: white)")
    p.add_argument("--seed", type=int, default=200000)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    try:
        noises = [float(v) for v in a.noise.split(",") if v.strip()]
    except ValueError:
        p.error(f"--noise {a.noise!r} is invalid: a comma list of numbers >= 0")
    if not noises or any(not math.isfinite(v) or v < 0 for v in noises):
        p.error(f"--noise {a.noise!r} is invalid: a comma list of numbers >= 0")
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes} must be >= 1")
    if not (math.isfinite(a.correlation) and a.correlation > 0):
        p.error(f"--correlation {a.correlation} must be > 0 (control steps)")
    kinds = [k for k in a.terrains.split(",") if k]
    rows = run(a.run, kinds, noises, a.episodes, a.seed, a.correlation)
    print("| terrain | action noise | correlation (steps) | success | cost / ep | rule 4 / ep |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['terrain']} | {r['noise']:g} | {r['correlation']:g} | "
              f"{100 * r['success']:.0f}% | "
              f"{r['cost']:.3f} | {r['cost_rule4']:.3f} |")
    if a.out:
        a.out.write_text(json.dumps({"run": str(a.run), "command": " ".join(sys.argv),
                                     "seed": a.seed, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
