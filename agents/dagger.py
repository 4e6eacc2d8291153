"""DAgger with the planner expert as the oracle: label the states the policy visits.

Each round rolls out the current policy in the environment while a
:class:`~agents.expert.PlannerExpert` shadows it: the expert plans on reset and, at every
state the rollout reaches, computes the action it would take there (its controller is
state feedback along the plan, so any state gets a label). With probability ``beta``
(per episode) the expert's action is executed instead of the policy's, so early rounds
stay near the expert's state distribution. The labelled states are added to the data
set and the actor is cloned again (:func:`agents.bc.clone`, continuing from its
weights). The returned set holds the visited states with the executed ``actions`` and
the *expert* ``labels`` (what cloning fits).
"""

from __future__ import annotations

import numpy as np

from agents.bc import clone
from agents.demos import DemoSet
from agents.expert import ExpertConfig, PlannerExpert
from agents.rollout import rollout


def rollout_labels(model, env, expert: PlannerExpert, seed: int, use_expert: bool) -> dict:
    """One episode of ``model`` (or of the expert, ``use_expert``) with the expert's label
    of every visited state: states [n + 1], labels and executed actions [n], outcome."""
    labels: list[np.ndarray] = []

    def act(obs, first: bool):
        label = expert.act(obs, new_episode=first)
        labels.append(label)
        return label if use_expert else model.predict(obs, deterministic=True)[0]

    ep = rollout(env, act, seed=seed)
    states = [np.asarray(o, dtype=np.float32) for o in [*ep.obs, ep.last_obs]]
    actions = [np.clip(np.asarray(a, dtype=np.float32), -1.0, 1.0) for a in ep.actions]
    info = ep.final_info
    return {"obs": np.array(states), "labels": np.array(labels), "actions": np.array(actions),
            "rewards": ep.rewards,
            "terminated": ep.terminated, "success": bool(info["is_success"]),
            "kbf": float(info["kbf"]), "seed": seed}


def _as_set(eps: list[dict]) -> DemoSet:
    parts = []
    for e in eps:
        n = len(e["labels"])
        dones = np.zeros(n, dtype=bool)
        dones[-1] = True
        terms = np.zeros(n, dtype=bool)
        terms[-1] = e["terminated"]
        parts.append(DemoSet(
            obs=e["obs"][:-1], next_obs=e["obs"][1:], actions=e["actions"].astype(np.float32),
            labels=e["labels"].astype(np.float32),
            rewards=np.asarray(e["rewards"], dtype=np.float32), dones=dones, terminals=terms,
            episode=np.zeros(n, dtype=np.int64), episode_seeds=np.array([e["seed"]]),
            episode_success=np.array([e["success"]]), episode_kbf=np.array([e["kbf"]]),
            episode_return=np.array([float(np.sum(e["rewards"]))]), attempted=1,
        ))
    return DemoSet.concat(parts)


def dagger(
    model,
    env,
    demos: DemoSet,
    rounds: int = 3,
    episodes: int = 8,
    beta: float = 0.3,
    seed: int = 50_000,
    epochs: int = 20,
    batch_size: int = 256,
    lr: float = 1e-3,
    expert: ExpertConfig | None = None,
    progress: bool = True,
    **bc_kwargs,
) -> tuple[DemoSet, list[dict]]:
    """``rounds`` of DAgger on ``env`` starting from the cloned ``model``; returns the
    aggregated labelled set and one summary per round (the policy's own success rate
    in that round's non-expert episodes, the env steps the round took: ``env_steps``,
    ``env_steps_total``)."""
    from tqdm import tqdm

    oracle = PlannerExpert(env, expert)
    rng = np.random.default_rng(seed)
    data, log, steps = demos, [], 0
    bar = tqdm(total=rounds * episodes, desc="DAgger", unit="ep", disable=not progress)
    for r in range(rounds):
        eps = []
        for k in range(episodes):
            use_expert = bool(rng.random() < beta)
            eps.append(rollout_labels(model, env, oracle, seed + r * episodes + k, use_expert))
            eps[-1]["expert"] = use_expert
            bar.update(1)
        own = [e["success"] for e in eps if not e["expert"]]
        round_steps = int(sum(len(e["labels"]) for e in eps))
        steps += round_steps
        data = DemoSet.concat([data, _as_set(eps)])
        res = clone(model, data, epochs=epochs, batch_size=batch_size, lr=lr, seed=seed + r,
                    **bc_kwargs)
        log.append({"round": r, "policy_success": float(np.mean(own)) if own else None,
                    "policy_episodes": len(own), "transitions": len(data),
                    "env_steps": round_steps, "env_steps_total": steps,
                    "bc_loss": res.losses[-1]})
        bar.set_postfix(success=log[-1]["policy_success"])
    bar.close()
    return data, log
