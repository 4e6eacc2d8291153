"""The trench job's demonstrations: episodes of the paper's procedure
(:class:`agents.trench_policy.PaperProcedure`) as an :class:`agents.demos.DemoSet`
(``demos.npz``, 2-D actions: entry x and K_bf request in [-1, 1])."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.trench_config import TrenchTrainConfig, make_env

ROW_KEYS = ("obs", "next_obs", "actions", "rewards", "dones", "terminals")


def run_demo_episode(env, policy, seed: int) -> tuple[dict[str, list], dict]:
    """One seeded episode of ``policy`` (``predict``): its transitions (:data:`ROW_KEYS`)
    and a summary (seed, cycles, success, mean requested K_bf, return, total time, rule
    cost)."""
    rows: dict[str, list] = {k: [] for k in ROW_KEYS}
    obs, _ = env.reset(seed=seed)
    total, cost, ks = 0.0, 0.0, []
    while True:
        a, _ = policy.predict(obs)
        nxt, r, term, trunc, info = env.step(a)
        for k, v in zip(ROW_KEYS, (obs, nxt, a, r, term or trunc, term), strict=True):
            rows[k].append(v)
        total += r
        cost += info["cost"]
        ks.append(info["kbf_request"])
        obs = nxt
        if term or trunc:
            break
    return rows, {"seed": int(seed), "cycles": int(info["cycles"]),
                  "success": bool(info["is_success"]), "kbf": float(np.mean(ks)),
                  "return": float(total), "total_time": float(info["total_time"]),
                  "cost": float(cost)}


def demo_set(episodes: list[tuple[dict, dict]], attempted: int, env_steps: int):
    """Kept episodes ``(rows, summary)`` -> an :class:`agents.demos.DemoSet` (labels = the
    executed actions)."""
    from agents.demos import DemoSet

    cat = {k: [v for rows, _ in episodes for v in rows[k]] for k in ROW_KEYS}
    ep = [i for i, (rows, _) in enumerate(episodes) for _ in rows["actions"]]
    act = np.asarray(cat["actions"], dtype=np.float32)
    summ = [s for _, s in episodes]
    return DemoSet(
        obs=np.asarray(cat["obs"], np.float32), next_obs=np.asarray(cat["next_obs"], np.float32),
        actions=act, labels=act.copy(), rewards=np.asarray(cat["rewards"], np.float32),
        dones=np.asarray(cat["dones"], bool), terminals=np.asarray(cat["terminals"], bool),
        episode=np.asarray(ep, np.int64),
        episode_seeds=np.asarray([s["seed"] for s in summ], np.int64),
        episode_success=np.asarray([s["success"] for s in summ], bool),
        episode_kbf=np.asarray([s["kbf"] for s in summ], np.float64),
        episode_return=np.asarray([s["return"] for s in summ], np.float64),
        attempted=attempted, env_steps=env_steps)


def collect_demos(cfg: TrenchTrainConfig, say=print):
    """``demo_episodes`` episodes of the paper's procedure -> an :class:`agents.demos.DemoSet`
    (labels = the procedure's actions)."""
    from agents.trench_policy import PaperProcedure

    env = make_env(cfg)
    pol = PaperProcedure(env, runway=cfg.runway)
    episodes = []
    for i in range(cfg.demo_episodes):
        rows, summ = run_demo_episode(env, pol, cfg.demo_seed + i)
        episodes.append((rows, summ))
        say(f"procedure episode {i + 1}/{cfg.demo_episodes} (seed {summ['seed']}): "
            f"{summ['cycles']} cycles, success {summ['success']}")
    env.close()
    return demo_set(episodes, cfg.demo_episodes, sum(len(r["actions"]) for r, _ in episodes))


def load_demos(path: Path):
    """A ``demos.npz`` this job wrote (2-D actions; :func:`agents.demos.load` checks the
    dig job's 4-D ones)."""
    import zipfile

    from agents.demos import ARRAYS, EPISODE_ARRAYS, DemoSet

    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k]) for k in ARRAYS + EPISODE_ARRAYS}
            d = DemoSet(**data, attempted=int(z["attempted"]), env_steps=int(z["env_steps"]))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"demonstration file {path} is corrupt or not a trench run's: "
                         f"{err}") from None
    if d.actions.ndim != 2 or d.actions.shape[1] != 2:
        raise ValueError(f"demonstration file {path} holds {d.actions.shape[1:]} actions, "
                         "not the trench env's 2")
    return d


__all__ = ["ROW_KEYS", "collect_demos", "demo_set", "load_demos", "run_demo_episode"]
