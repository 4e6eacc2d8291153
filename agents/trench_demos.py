"""The trench job's demonstrations: episodes of the paper's procedure
(:class:`agents.trench_policy.PaperProcedure`) as an :class:`agents.demos.DemoSet`
(``demos.npz``, 2-D actions: entry x and K_bf request in [-1, 1])."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.trench_config import TrenchTrainConfig, make_env


def collect_demos(cfg: TrenchTrainConfig, say=print):
    """``demo_episodes`` episodes of the paper's procedure -> an :class:`agents.demos.DemoSet`
    (labels = the procedure's actions)."""
    from agents.demos import DemoSet
    from agents.trench_policy import PaperProcedure

    env = make_env(cfg)
    pol = PaperProcedure(env, runway=cfg.runway)
    rows: dict[str, list] = {k: [] for k in ("obs", "next_obs", "actions", "rewards", "dones",
                                             "terminals", "episode")}
    seeds, succ, kbf, ret = [], [], [], []
    for i in range(cfg.demo_episodes):
        seed = cfg.demo_seed + i
        obs, _ = env.reset(seed=seed)
        total, ks = 0.0, []
        while True:
            a, _ = pol.predict(obs)
            nxt, r, term, trunc, info = env.step(a)
            for k, v in (("obs", obs), ("next_obs", nxt), ("actions", a), ("rewards", r),
                         ("dones", term or trunc), ("terminals", term), ("episode", i)):
                rows[k].append(v)
            total += r
            ks.append(info["kbf_request"])
            obs = nxt
            if term or trunc:
                break
        seeds.append(seed)
        succ.append(bool(info["is_success"]))
        kbf.append(float(np.mean(ks)))
        ret.append(total)
        say(f"procedure episode {i + 1}/{cfg.demo_episodes} (seed {seed}): "
            f"{info['cycles']} cycles, success {info['is_success']}")
    env.close()
    act = np.asarray(rows["actions"], dtype=np.float32)
    return DemoSet(
        obs=np.asarray(rows["obs"], np.float32), next_obs=np.asarray(rows["next_obs"], np.float32),
        actions=act, labels=act.copy(), rewards=np.asarray(rows["rewards"], np.float32),
        dones=np.asarray(rows["dones"], bool), terminals=np.asarray(rows["terminals"], bool),
        episode=np.asarray(rows["episode"], np.int64),
        episode_seeds=np.asarray(seeds, np.int64), episode_success=np.asarray(succ, bool),
        episode_kbf=np.asarray(kbf, np.float64), episode_return=np.asarray(ret, np.float64),
        attempted=cfg.demo_episodes, env_steps=len(act))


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


__all__ = ["collect_demos", "load_demos"]
