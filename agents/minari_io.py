"""Demonstrations as Minari datasets (optional extra ``[minari]``: ``minari[hdf5]``).

:func:`to_minari` writes a :class:`~agents.demos.DemoSet` as a Minari dataset: one
Minari episode per demonstration episode (``observations`` ``[n+1]``: the episode's
states and its last ``next_obs``; ``actions``: the executed actions; ``rewards``;
``terminations``/``truncations`` from ``terminals``/``dones``), the expert's labels and
the episode's outcome in ``infos`` (``expert_action`` ``[n+1, 4]``, row ``t`` the label
of observation ``t``, the last row zero; ``episode_success``/``episode_kbf`` repeated),
the reset seed as ``infos["episode_seed"]`` (and the episode's ``seed``), and the
environment's spec (the registered
``ExcavGym/UR5Dig-v0`` on the terrain kinds drawn, a non-default ``EnvConfig`` as a
plain dict), so ``minari.load_dataset(ID).recover_environment()`` builds the env.
:func:`from_minari` reads one back (what ``train.py --demos minari:ID`` uses, through
:func:`agents.demos.load`).

Command line::

    python -m agents.minari_io runs/<run>/demos.npz excavgym/ur5dig-expert-v0

(the kinds and ``env`` of the run folder's ``config.yaml`` when there is one, else
``--terrains``); datasets go where Minari keeps them (``MINARI_DATASETS_PATH``, default
``~/.minari/datasets``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np

from agents.demos import DemoSet

PREFIX = "minari:"
"""``--demos minari:ID``: a Minari dataset instead of a ``.npz`` file."""
MISSING = ("Minari datasets need the package minari with h5py: pip install 'minari[hdf5]' "
           "(or pip install -e '.[minari]')")


def _minari():
    try:
        import h5py  # noqa: F401  (minari's default storage)
        import minari
    except ImportError:
        raise ValueError(MISSING) from None
    return minari


def env_spec(kinds=("flat", "slope"), env_cfg=None):
    """The ``EnvSpec`` of ``ExcavGym/UR5Dig-v0`` drawing ``kinds`` in ``env_cfg`` (``None``:
    the registered environment), its kwargs JSON-serialisable."""
    import gymnasium as gym

    from agents.envs import ENV_ID, terrain_kwargs
    from excav_gym.config_loader import to_dict

    kw = terrain_kwargs(tuple(kinds), env_cfg)
    steps = kw.pop("max_episode_steps", None)
    if "config" in kw and not isinstance(kw["config"], dict):
        kw["config"] = to_dict(kw["config"])
    spec = gym.spec(ENV_ID)
    return dataclasses.replace(spec, kwargs={**spec.kwargs, **kw},
                               max_episode_steps=steps or spec.max_episode_steps)


def to_minari(demos: DemoSet, dataset_id: str, kinds=("flat", "slope"), env_cfg=None,
              description: str | None = None):
    """Write ``demos`` as the Minari dataset ``dataset_id``; returns the ``MinariDataset``.
    ``ValueError`` when the id exists already or minari is missing."""
    minari = _minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer

    demos.check()
    buffers = []
    for e in range(demos.n_episodes):
        idx = np.flatnonzero(demos.episode == e)
        n = len(idx)
        obs = np.concatenate([demos.obs[idx], demos.next_obs[idx[-1:]]], axis=0)
        labels = np.concatenate([demos.labels[idx], np.zeros((1, demos.labels.shape[1]),
                                                             demos.labels.dtype)], axis=0)
        terms = demos.terminals[idx].astype(bool)
        truncs = (demos.dones[idx] & ~demos.terminals[idx]).astype(bool)
        buffers.append(EpisodeBuffer(
            id=e, seed=int(demos.episode_seeds[e]), observations=obs,
            actions=demos.actions[idx], rewards=demos.rewards[idx].astype(np.float64),
            terminations=terms, truncations=truncs,
            infos={"expert_action": labels,
                   "episode_success": np.full(n + 1, bool(demos.episode_success[e])),
                   "episode_kbf": np.full(n + 1, float(demos.episode_kbf[e])),
                   "episode_seed": np.full(n + 1, int(demos.episode_seeds[e]), np.int64)}))
    spec = env_spec(kinds, env_cfg)
    with warnings.catch_warnings():  # minari's notes on the optional metadata
        warnings.filterwarnings("ignore", message=".*is set to None", category=UserWarning)
        try:
            return minari.create_dataset_from_buffers(
                dataset_id, buffers, env=spec,
                algorithm_name="excav-gym planner expert (DART)", author="excav-gym",
                description=description or (
                    f"{demos.n_episodes} planner-expert demonstrations on {', '.join(kinds)} "
                    f"({demos.attempted} attempted); infos: expert_action (the label of each "
                    "observation), episode_success, episode_kbf, episode_seed"))
        except ValueError as err:
            raise ValueError(str(err).splitlines()[0]) from None


def from_minari(dataset_id: str) -> DemoSet:
    """A :class:`DemoSet` of the Minari dataset ``dataset_id`` (labels: ``infos
    ["expert_action"]`` when present, else the actions); ``ValueError`` naming it when it
    cannot be loaded."""
    minari = _minari()
    try:
        ds = minari.load_dataset(dataset_id)
    except Exception as err:  # minari raises FileNotFoundError, ValueError, KeyError...
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"Minari dataset {dataset_id!r} cannot be loaded: {first}") from None
    parts: dict[str, list] = {k: [] for k in ("obs", "next_obs", "actions", "labels", "rewards",
                                              "dones", "terminals", "episode")}
    seeds, success, kbf, ret = [], [], [], []
    for e, ep in enumerate(ds.iterate_episodes()):
        obs = np.asarray(ep.observations, dtype=np.float32)
        acts = np.asarray(ep.actions, dtype=np.float32)
        n = len(acts)
        info = ep.infos or {}
        labels = np.asarray(info.get("expert_action", acts), dtype=np.float32)[:n]
        term = np.asarray(ep.terminations, dtype=bool)
        trunc = np.asarray(ep.truncations, dtype=bool)
        done = term | trunc
        done[-1] = True  # the episode ends here whatever the flags say
        rewards = np.asarray(ep.rewards, dtype=np.float32)
        parts["obs"].append(obs[:-1])
        parts["next_obs"].append(obs[1:])
        parts["actions"].append(acts)
        parts["labels"].append(labels)
        parts["rewards"].append(rewards)
        parts["dones"].append(done)
        parts["terminals"].append(term)
        parts["episode"].append(np.full(n, e, dtype=np.int64))
        seeds.append(int(np.asarray(info.get("episode_seed", [e]))[-1]))
        success.append(bool(np.asarray(info.get("episode_success", [True]))[-1]))
        kbf.append(float(np.asarray(info.get("episode_kbf", [np.nan]))[-1]))
        ret.append(float(np.sum(rewards, dtype=np.float64)))
    if not seeds:
        raise ValueError(f"Minari dataset {dataset_id!r} holds no episodes")
    return DemoSet(**{k: np.concatenate(v) for k, v in parts.items()},
                   episode_seeds=np.array(seeds, dtype=np.int64),
                   episode_success=np.array(success, dtype=bool),
                   episode_kbf=np.array(kbf, dtype=np.float64),
                   episode_return=np.array(ret, dtype=np.float64),
                   attempted=len(seeds)).check(f"Minari dataset {dataset_id!r}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.minari_io",
                                description="Export a demonstration file (.npz) as a Minari "
                                            "dataset.")
    p.add_argument("demos", type=Path, help="demonstration file (.npz, agents.demos.save)")
    p.add_argument("dataset_id", help="Minari dataset id, e.g. excavgym/ur5dig-expert-v0")
    p.add_argument("--terrains", default=None,
                   help="terrain kinds the demos were collected on (default: the run folder's "
                        "train_terrains, else flat,slope)")
    a = p.parse_args(argv)
    from agents import demos as demos_mod

    try:
        d = demos_mod.load(a.demos)
        kinds, env_cfg = ("flat", "slope"), None
        run_cfg = a.demos.parent / "config.yaml"
        if run_cfg.is_file():
            from agents.config import load

            cfg = load(run_cfg)
            kinds, env_cfg = cfg.train_terrains, cfg.env
        if a.terrains:
            kinds = tuple(k for k in a.terrains.split(",") if k)
        ds = to_minari(d, a.dataset_id, kinds, env_cfg)
    except ValueError as err:
        print(f"python -m agents.minari_io: error: {err}", file=sys.stderr)
        return 2
    print(f"Minari dataset {a.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} "
          f"steps (train from it: python train.py --demos {PREFIX}{a.dataset_id})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
