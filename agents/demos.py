"""Expert demonstrations: collected in parallel, stored atomically as ``.npz``.

A :class:`DemoSet` holds transitions in time order with ``episode`` indices:
``obs``/``next_obs`` ``[N, obs_dim]`` float32, ``actions`` ``[N, 4]`` float32 (the
environment's normalised actions, as executed), ``labels`` ``[N, 4]`` float32 (the
expert's action in that state: what behaviour cloning fits; equal to ``actions`` unless
the collection injected noise), ``rewards`` ``[N]``, ``dones`` ``[N]`` (the episode
ended at this step), ``terminals`` ``[N]`` (it ended by termination, not the time limit:
what a replay buffer bootstraps on), ``episode`` ``[N]`` int, plus per-episode
``episode_seeds``, ``episode_success``, ``episode_kbf`` and ``episode_return``.

:func:`collect` runs :class:`~agents.expert.PlannerExpert` episodes on seeded resets in a
process pool (one env and expert per worker, a tqdm bar over episodes). With ``noise > 0``
the executed action is the expert's plus Gaussian noise of that std (clipped to
``[-1, 1]``, seeded per episode) while the label stays the expert's action (DART, Laskey
et al. 2017): the demonstrations then also cover the states just off the expert's path,
labelled with the expert's correction back, which is what a cloned policy needs when its
own small errors take it there; :func:`save`
writes atomically (:func:`excav_gym.fileio.atomic_write`); :func:`load` validates the file and
raises ``ValueError`` naming it when it is missing, unreadable or inconsistent.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from excav_gym.fileio import atomic_write

if TYPE_CHECKING:
    from agents.config import ExpertConfig
    from excav_gym.envs.config import EnvConfig

ARRAYS = ("obs", "next_obs", "actions", "labels", "rewards", "dones", "terminals", "episode")
EPISODE_ARRAYS = ("episode_seeds", "episode_success", "episode_kbf", "episode_return")
FORMAT_VERSION = 2


@dataclass(frozen=True)
class DemoSet:
    obs: np.ndarray
    next_obs: np.ndarray
    actions: np.ndarray
    labels: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    terminals: np.ndarray
    episode: np.ndarray
    episode_seeds: np.ndarray
    episode_success: np.ndarray
    episode_kbf: np.ndarray
    episode_return: np.ndarray
    attempted: int = 0
    env_steps: int = 0
    """Env steps the collection ran, dropped (failed) episodes included (0: unknown)."""

    def __len__(self) -> int:
        return int(len(self.actions))

    @property
    def n_episodes(self) -> int:
        return int(len(self.episode_seeds))

    @property
    def steps_used(self) -> int:
        """Env steps these demonstrations cost: ``env_steps`` when recorded (it counts the
        dropped episodes too), else the kept transitions."""
        return max(int(self.env_steps), len(self))

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.episode_success)) if self.n_episodes else 0.0

    def check(self, name: str = "demonstrations") -> DemoSet:
        """Raise ``ValueError`` (naming ``name``) unless shapes and values are consistent."""
        n = len(self.actions)
        if n == 0:
            raise ValueError(f"{name}: no transitions")
        if self.obs.ndim != 2 or self.next_obs.shape != self.obs.shape or len(self.obs) != n:
            raise ValueError(
                f"{name}: obs {self.obs.shape} / next_obs {self.next_obs.shape} do not match "
                f"{n} actions"
            )
        for k in ("actions", "labels"):
            a = getattr(self, k)
            if a.ndim != 2 or a.shape != (n, 4):
                raise ValueError(f"{name}: {k} have shape {a.shape}, expected ({n}, 4)")
        for k in ("rewards", "dones", "terminals", "episode"):
            if getattr(self, k).shape != (n,):
                raise ValueError(f"{name}: {k} has shape {getattr(self, k).shape}, expected ({n},)")
        m = len(self.episode_seeds)
        for k in EPISODE_ARRAYS:
            if getattr(self, k).shape != (m,):
                raise ValueError(f"{name}: {k} has shape {getattr(self, k).shape}, expected ({m},)")
        if self.episode.min() < 0 or self.episode.max() >= m:
            raise ValueError(f"{name}: episode indices outside [0, {m})")
        for k in ("obs", "next_obs", "actions", "labels", "rewards"):
            if not np.all(np.isfinite(getattr(self, k))):
                raise ValueError(f"{name}: {k} holds NaN or inf")
        for k in ("actions", "labels"):
            if np.any(np.abs(getattr(self, k)) > 1.0 + 1e-6):
                raise ValueError(f"{name}: {k} outside [-1, 1]")
        return self

    @classmethod
    def concat(cls, parts: list[DemoSet], attempted: int | None = None,
               env_steps: int | None = None) -> DemoSet:
        """Join episode-wise sets, renumbering episodes."""
        out: dict[str, list] = {f.name: [] for f in fields(cls)
                                if f.name not in ("attempted", "env_steps")}
        offset = 0
        for p in parts:
            for k in ARRAYS:
                out[k].append(getattr(p, k) + (offset if k == "episode" else 0))
            for k in EPISODE_ARRAYS:
                out[k].append(getattr(p, k))
            offset += p.n_episodes
        arrays = {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}
        att = sum(p.attempted for p in parts) if attempted is None else attempted
        steps = sum(p.steps_used for p in parts) if env_steps is None else env_steps
        return cls(**arrays, attempted=att, env_steps=steps)


# --------------------------------------------------------------------- collection
_WORKER: dict = {}


def _init_worker(kinds: tuple[str, ...], expert: ExpertConfig | None, noise: float = 0.0,
                 env_cfg: EnvConfig | None = None) -> None:
    import torch

    torch.set_num_threads(1)
    from agents.envs import make_env
    from agents.expert import PlannerExpert

    env = make_env(kinds, env=env_cfg)
    _WORKER["env"] = env
    _WORKER["expert"] = PlannerExpert(env, expert)
    _WORKER["noise"] = float(noise)


def _episode(seed: int) -> dict:
    from agents.expert import run_episode

    env, expert = _WORKER["env"], _WORKER["expert"]
    out = run_episode(env, expert, seed=seed, noise=_WORKER.get("noise", 0.0))
    obs = np.asarray(out["obs"], dtype=np.float32)
    info = out["final_info"]
    last_obs = np.asarray(out["last_obs"], dtype=np.float32)
    n = len(obs)
    dones = np.zeros(n, dtype=bool)
    dones[-1] = True
    terminals = np.zeros(n, dtype=bool)
    terminals[-1] = out["terminated"]
    return {
        "seed": seed,
        "obs": obs,
        "next_obs": np.concatenate([obs[1:], last_obs[None]], axis=0),
        "actions": np.asarray(out["actions"], dtype=np.float32),
        "labels": np.asarray(out["labels"], dtype=np.float32),
        "rewards": np.asarray(out["rewards"], dtype=np.float32),
        "dones": dones,
        "terminals": terminals,
        "success": bool(info["is_success"]),
        "kbf": float(info["kbf"]),
        "return": float(np.sum(out["rewards"])),
    }


def _part(ep: dict) -> DemoSet:
    n = len(ep["actions"])
    return DemoSet(
        obs=ep["obs"], next_obs=ep["next_obs"], actions=ep["actions"], labels=ep["labels"],
        rewards=ep["rewards"],
        dones=ep["dones"], terminals=ep["terminals"], episode=np.zeros(n, dtype=np.int64),
        episode_seeds=np.array([ep["seed"]], dtype=np.int64),
        episode_success=np.array([ep["success"]]),
        episode_kbf=np.array([ep["kbf"]], dtype=np.float64),
        episode_return=np.array([ep["return"]], dtype=np.float64),
        attempted=1,
        env_steps=n,
    )


def collect(
    n_episodes: int,
    seed: int = 0,
    kinds=("flat", "slope", "random"),
    workers: int = 2,
    only_success: bool = True,
    expert: ExpertConfig | None = None,
    progress: bool = True,
    max_attempts: int | None = None,
    noise: float = 0.0,
    env: EnvConfig | None = None,
    backend: str = "process",
    ray_address: str | None = None,
) -> DemoSet:
    """``n_episodes`` expert episodes on resets seeded ``seed, seed+1, ...`` (failed
    episodes are skipped when ``only_success``; at most ``max_attempts`` resets, default
    ``2 * n_episodes + 4``). ``workers <= 1`` runs in this process. ``noise``: std of
    the Gaussian noise added to the executed actions (labels stay the expert's);
    ``expert``/``env``: the expert's and the environment's configuration (``None``: the
    defaults). ``backend="ray"``: the episodes run on ``workers`` Ray actors
    (:class:`excav_gym.parallel.RayPool`; the cluster at ``ray_address``, else a local Ray)
    instead of the process pool; the same seeds, the same demonstrations."""
    from tqdm import tqdm

    from excav_gym.parallel import BACKENDS, open_pool

    if n_episodes < 1:
        raise ValueError(f"n_episodes={n_episodes} is invalid: at least 1")
    if not (np.isfinite(noise) and 0.0 <= noise <= 1.0):
        raise ValueError(f"noise={noise!r} is invalid: allowed [0, 1]")
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is invalid; allowed: {', '.join(BACKENDS)}")
    kinds = tuple(kinds)
    limit = max_attempts or 2 * n_episodes + 4
    kept: list[dict] = []
    attempted, used = 0, 0
    bar = tqdm(total=n_episodes, desc="expert demos", unit="ep", disable=not progress)

    def take(ep: dict) -> None:
        nonlocal used
        used += len(ep["actions"])
        if (ep["success"] or not only_success) and len(kept) < n_episodes:
            kept.append(ep)
            bar.update(1)

    # process: a spawn pool, one BLAS/OpenMP thread per worker (workers <= 1: in this
    # process); ray: Ray actors. Either way the same seeds, in the same batches.
    with open_pool(backend, workers, _episode, _init_worker, (kinds, expert, noise, env),
                   address=ray_address, context="spawn") as pool:
        next_seed = seed
        while len(kept) < n_episodes and attempted < limit:
            batch = min(limit - attempted, max(n_episodes - len(kept), workers))
            seeds = range(next_seed, next_seed + batch)
            next_seed += batch
            attempted += batch
            for ep in pool.map(seeds):
                take(ep)
    bar.close()
    if not kept:
        raise RuntimeError(f"the expert succeeded in none of {attempted} episodes")
    kept.sort(key=lambda e: e["seed"])
    return DemoSet.concat([_part(e) for e in kept], attempted=attempted, env_steps=used).check()


# --------------------------------------------------------------------- files
def save(demos: DemoSet, path: str | os.PathLike) -> Path:
    """Write ``demos`` to ``path`` (``.npz``) atomically."""
    return atomic_write(path, lambda f: np.savez_compressed(
        f,
        format_version=np.array(FORMAT_VERSION),
        attempted=np.array(demos.attempted),
        env_steps=np.array(demos.env_steps),
        **{k: getattr(demos, k) for k in ARRAYS + EPISODE_ARRAYS},
    ))


def load(path: str | os.PathLike) -> DemoSet:
    """Read and validate a demonstration file; ``ValueError`` naming it otherwise.
    ``minari:ID``: the Minari dataset ``ID`` (:func:`agents.minari_io.from_minari`)."""
    if str(path).startswith("minari:"):
        from agents.minari_io import from_minari

        return from_minari(str(path)[len("minari:"):])
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"demonstration file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            # version 1 files have no labels: their actions are the expert's labels
            need = [k for k in ARRAYS + EPISODE_ARRAYS if k != "labels"]
            missing = [k for k in need if k not in z.files]
            if missing:
                raise ValueError(f"demonstration file {path} lacks {', '.join(missing)}")
            data = {k: np.asarray(z[k]) for k in need}
            data["labels"] = np.asarray(z["labels"] if "labels" in z.files else z["actions"])
            attempted = int(z["attempted"]) if "attempted" in z.files else 0
            env_steps = int(z["env_steps"]) if "env_steps" in z.files else 0
    except ValueError as err:
        if str(err).startswith(f"demonstration file {path}"):
            raise
        raise ValueError(f"demonstration file {path} is corrupt: {err}") from None
    except (OSError, zipfile.BadZipFile, EOFError, KeyError) as err:
        raise ValueError(f"demonstration file {path} is corrupt or unreadable: {err}") from None
    demos = DemoSet(
        obs=data["obs"].astype(np.float32),
        next_obs=data["next_obs"].astype(np.float32),
        actions=data["actions"].astype(np.float32),
        labels=data["labels"].astype(np.float32),
        rewards=data["rewards"].astype(np.float32),
        dones=data["dones"].astype(bool),
        terminals=data["terminals"].astype(bool),
        episode=data["episode"].astype(np.int64),
        episode_seeds=data["episode_seeds"].astype(np.int64),
        episode_success=data["episode_success"].astype(bool),
        episode_kbf=data["episode_kbf"].astype(np.float64),
        episode_return=data["episode_return"].astype(np.float64),
        attempted=attempted,
        env_steps=env_steps,
    )
    return demos.check(f"demonstration file {path}")
