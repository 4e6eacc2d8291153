"""Typed, frozen training configuration, loadable from YAML (unknown keys are errors).

:class:`TrainConfig` holds everything a run needs, the environment's
:class:`~excav_gym.envs.config.EnvConfig` (``env``) and the planner expert's
:class:`ExpertConfig` (``expert``) included; :func:`load` reads a YAML file over the
defaults (a key that does not exist raises ``ValueError`` naming it, dotted for nested
sections: ``bc.epochz``); :func:`to_dict`/:func:`dump` give the resolved form a run
folder stores. Loading is :func:`excav_gym.config_loader.from_dict` (re-exported here as
``from_mapping``), checking :mod:`excav_gym.validate`. No ``eval`` of strings anywhere:
values are plain YAML scalars and lists.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from excav_gym.config_loader import from_dict, load_yaml, merge, to_dict
from excav_gym.envs.config import TERRAIN_KINDS, EnvConfig
from excav_gym.terrain_shapes import HELDOUT_SHAPES, TRAIN_FAMILIES, WIDE
from excav_gym.validate import distinct_subset, finite, int_min, interval, nonneg, one_of, positive

WIDE_ONLY = tuple(k for k in WIDE if k not in TERRAIN_KINDS)

from_mapping = from_dict

EVAL_TERRAINS: tuple[str, ...] = (*TERRAIN_KINDS, *WIDE_ONLY, *HELDOUT_SHAPES)
"""What ``eval.terrains`` may list: the default kinds, the ``wide`` family's extra kinds
and the held-out shapes (:mod:`excav_gym.terrain_shapes`)."""
"""The config loader under its historical name (:func:`excav_gym.config_loader.from_dict`)."""


@dataclass(frozen=True)
class DemoConfig:
    """Expert demonstrations: ``episodes`` successful episodes on resets seeded from
    ``seed`` (on the training terrains), collected by ``workers`` processes, the executed
    actions with Gaussian ``noise`` (std, labels stay the expert's: DART); or read from
    ``file`` (a ``.npz`` from :func:`agents.demos.save`, or ``minari:ID``) instead.
    ``backend``: ``process`` (this machine's process pool) or ``ray`` (Ray actors, on the
    cluster at ``ray_address``, else a local Ray)."""

    episodes: int = 400
    workers: int = 2
    seed: int = 1000
    noise: float = 0.03
    file: str | None = None
    backend: str = "process"
    ray_address: str | None = None

    def __post_init__(self) -> None:
        int_min("demos.episodes", self.episodes, 1)
        interval("demos.noise", self.noise, 0.0, 1.0)
        int_min("demos.workers", self.workers, 1)
        int_min("demos.seed", self.seed, 0)
        from agents.distributed import BACKENDS

        one_of("demos.backend", self.backend, BACKENDS)


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning and the warm start around it.

    ``epochs``/``batch_size``/``lr``: the cloning fit; ``ppo_log_std``: PPO's frozen
    log-std while cloning; ``sac_log_std``: the log-std SAC's actor is pulled to (null:
    leave it); ``critic_steps``: critic-only updates on the demo-filled replay buffer;
    ``dagger_rounds``/``dagger_episodes``/``dagger_beta``: DAgger rounds after cloning
    (episodes per round, probability an episode is driven by the expert);
    ``reg_alpha``: while RL trains, the actor's gradient is TD3+BC's with this alpha
    (behaviour cloning on the demonstrations weighed against the normalised Q term;
    0: off), the Q term normalised by ``reg_norm`` (``"q"``: TD3+BC's ``mean |Q|``;
    ``"dq_da"``: the mean norm of the critic's action gradient, which bounds how far the
    Q term can pull the actor from the demonstrations, ~``alpha`` in scaled action units,
    whatever the critic's slope); ``freeze_steps``/``actor_lr_scale``: the actor's optimizer step is skipped
    for the first ``freeze_steps`` RL steps and then taken at ``actor_lr_scale`` x the
    learning rate (SAC/TD3 warm starts; see :class:`agents.callbacks.ActorGuard`);
    ``anchor``: weight of ``MSE(pi(s), pi_0(s))`` on *replay* states (``pi_0``: the actor
    the session starts from, frozen), a trust region that also holds the actor off the
    demonstrated states (0: off).
    """

    epochs: int = 200
    batch_size: int = 256
    lr: float = 1e-3
    ppo_log_std: float = -1.0
    sac_log_std: float | None = -1.5
    critic_steps: int = 2000
    dagger_rounds: int = 0
    dagger_episodes: int = 8
    dagger_beta: float = 0.3
    reg_alpha: float = 0.05
    reg_norm: str = "q"
    freeze_steps: int = 2000
    actor_lr_scale: float = 0.1
    anchor: float = 10.0

    def __post_init__(self) -> None:
        from agents.callbacks import REG_NORMS

        one_of("bc.reg_norm", self.reg_norm, REG_NORMS)
        int_min("bc.epochs", self.epochs, 0)
        int_min("bc.batch_size", self.batch_size, 1)
        positive("bc.lr", self.lr)
        finite("bc.ppo_log_std", self.ppo_log_std)
        if self.sac_log_std is not None:
            finite("bc.sac_log_std", self.sac_log_std)
        int_min("bc.critic_steps", self.critic_steps, 0)
        int_min("bc.dagger_rounds", self.dagger_rounds, 0)
        int_min("bc.dagger_episodes", self.dagger_episodes, 1)
        interval("bc.dagger_beta", self.dagger_beta, 0.0, 1.0)
        nonneg("bc.reg_alpha", self.reg_alpha)
        int_min("bc.freeze_steps", self.freeze_steps, 0)
        positive("bc.actor_lr_scale", self.actor_lr_scale)
        nonneg("bc.anchor", self.anchor)


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation: ``episodes`` seeded tasks (from ``seed``) per terrain kind in
    ``terrains`` (kinds outside ``TrainConfig.train_terrains`` are reported as held
    out), the policy and the planner expert on the same tasks; ``every`` env steps a
    learning-curve point on ``curve_episodes`` tasks of the training terrains (0: off);
    ``plot_paths`` tasks drawn as policy-vs-planner bucket paths; ``shield``: also the
    final policy through the rule shield (:mod:`excav_gym.shield`), its own row."""

    episodes: int = 8
    seed: int = 100_000
    terrains: tuple[str, ...] = ("flat", "slope", "random")
    every: int = 2000
    curve_episodes: int = 10
    plot_paths: int = 3
    shield: bool = True

    def __post_init__(self) -> None:
        int_min("eval.episodes", self.episodes, 1)
        int_min("eval.seed", self.seed, 0)
        distinct_subset("eval.terrains", self.terrains, EVAL_TERRAINS)
        int_min("eval.every", self.every, 0)
        int_min("eval.curve_episodes", self.curve_episodes, 1)
        int_min("eval.plot_paths", self.plot_paths, 0)


@dataclass(frozen=True)
class ExpertConfig:
    """Planner and controller settings of the expert.

    ``kbf_margin``: the planned band is the target shrunk by this much on each side (at
    least ``min_band`` wide); ``objective``/``n_starts``/``max_iter``: planner options;
    ``entry_offsets``: entry points (m along the plane from the tip) tried in turn, each
    with its own planner seed, until a plan keeps the arm clearance; ``speed_frac``:
    cruise speed of the fastest joint along the path, as a fraction of ``vmax``;
    ``ramp``/``floor``: the speed rises from ``floor`` x cruise to cruise over ``ramp``
    (path arc in seconds at full speed) after the start and around the pre-entry
    corner; ``path_points``: samples of the planned path; ``kp``: P gain (1/s); ``pre_entry``: distance (m) of the pre-entry point back along the entry
    direction; ``lift_frac``: fastest joint speed while lifting; ``exit_length``: the
    exit direction is the tip's over the plan's last this many metres;
    ``lift_heading_deg``/``lift_turn``: the heading the lift turns to
    (clockwise only) and over how many metres; ``clearance``: the arm clearance (m) a
    plan must keep above the terrain at each of ``env.clearance_names`` (elbow, wrist 1,
    wrist 3, flange: the PyBullet meshes reach further than the clearance spheres, and
    digging piles soil up), else the next entry point is tried (and the plan with the
    best margin used when none keeps it); ``push_margin``/``exit_heading_margin_deg``: rule 5
    and rule 7 margins of the plans (:meth:`plan_rules`); ``smooth_entry``: the pre-entry
    heading is extrapolated back from the plan's initial heading rate, so the entry
    line joins the plan without a jump in the joint velocities (``False``: the plan's
    first heading, a jump of ~0.2-0.3 in the wrist action a cloned policy blurs into a
    rule-4 turn). ``box``: the planner's SLSQP trust region (:data:`planners.request.BOXES`;
    ``None``: the objective's own). The expert keeps the restart boxes. On 10 flat
    `UR5Dig-v0` tasks the moving box's time plans executed with 5x the rule cost
    (docs/results/planner_moving_box/README.md). Most of that was plans leaving the soil
    early, which the ``in_soil`` constraint removed: now 0.044 against 0.014 per episode.
    But in the trench (30 training terrains, 2026-12-22) the procedure on the moving box
    still lost: 23/30 against 29/30, 4.87 against 2.83 cycles, 57 against 16 requests
    without a dig, 24 against 5 arm contacts (docs/results/planner_in_soil/README.md).
    """

    kbf_margin: float = 0.22
    min_band: float = 0.06
    objective: str = "length"
    n_starts: int = 6
    max_iter: int = 150
    entry_offsets: tuple[float, ...] = (0.0, -0.03, 0.03, -0.06)
    speed_frac: float = 0.75
    kp: float = 4.0
    pre_entry: float = 0.015
    lift_frac: float = 0.7
    exit_length: float = 0.01
    ramp: float = 0.3
    floor: float = 0.2
    path_points: int = 600
    clearance: tuple[float, ...] = (0.05, 0.07, 0.03, 0.005)
    lift_heading_deg: float = 115.0
    lift_turn: float = 0.04
    seed: int = 0
    push_margin: float = 0.1
    exit_heading_margin_deg: float = 0.0
    smooth_entry: bool = True
    box: str | None = "restart"

    def __post_init__(self) -> None:
        for name in ("speed_frac", "lift_frac"):
            interval(f"expert.{name}", getattr(self, name), 0.0, 1.0, lo_open=True)
        nonneg("expert.kp", self.kp)
        nonneg("expert.kbf_margin", self.kbf_margin)
        positive("expert.min_band", self.min_band)
        interval("expert.push_margin", self.push_margin, 0.0, 0.5, hi_open=True)
        interval("expert.exit_heading_margin_deg", self.exit_heading_margin_deg, 0.0, 30.0,
                 hi_open=True)
        from planners.request import BOXES

        if self.box is not None and self.box not in BOXES:
            raise ValueError(f"expert.box={self.box!r} is invalid: allowed {', '.join(BOXES)} or null")

    def plan_rules(self, rules):
        """The rules the expert plans with: ``rules`` with rule 5 tightened by
        ``push_margin`` (the planned tip motion keeps ``unit(t) . n_int(h) >= push_margin``
        below the surface) and rule 7's exit-heading cone narrowed by
        ``exit_heading_margin_deg``: a learner that imitates the plan with a small error
        (or leaves the soil a little early) still satisfies the environment's rules."""
        if self.push_margin == 0.0 and self.exit_heading_margin_deg == 0.0:
            return rules
        return dataclasses.replace(
            rules, push_tol=rules.push_tol - self.push_margin,
            exit_heading_cone=rules.exit_heading_cone - math.radians(self.exit_heading_margin_deg))


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    ``algo``: sac, td3 or ppo; ``warmstart``: a mode of :data:`agents.warmstart.WARM_STARTS`;
    ``timesteps``: env steps of RL training (> 0); ``n_envs``: parallel envs
    (subprocesses when > 1); ``seed``: the run's seed (model, envs); ``train_terrains``:
    terrain kinds the agent trains on; ``checkpoint_every``: env steps between
    checkpoints; ``residual_scale``: the residual mode's correction bound;
    ``td3_noise``: TD3's Gaussian exploration noise (std in scaled action units);
    ``td3_noise_steps``: its correlation time in control steps (1: white noise; more:
    :class:`~agents.action_noise.CorrelatedActionNoise`, the same stationary std);
    ``train_terrains`` may instead be ``[wide]`` alone, the wider family of
    :mod:`excav_gym.terrain_shapes` (``eval.terrains`` may also list its ``waves`` and the
    held-out shapes ``mound``, ``trench``, ``step``, ``bumps``, ``tilt``, ``steep``);
    ``cost_penalty``: the training reward is the env reward minus this times the step's
    rule cost (the rules as a Lagrangian penalty with a fixed multiplier; 0: off);
    ``constraint``: ``penalty`` (that fixed multiplier) or ``lagrangian`` (the multiplier
    starts at ``cost_penalty`` and is adapted by dual ascent so that the mean episode cost
    stays under ``cost_budget``: ``lambda <- clip(lambda + lagrange_lr * (cost -
    cost_budget), 0, lagrange_max)`` every ``lagrange_update_episodes`` training
    episodes; :mod:`agents.lagrangian`); ``lagrange_cost_source``: the cost of that step,
    ``training`` (those training episodes, exploration noise included) or
    ``deterministic`` (``lagrange_probe_episodes`` noise-free episodes of the current
    policy on the training terrains, their env steps counted apart);
    ``algo_kwargs``: SB3 constructor overrides; ``expert``: the planner expert (demos,
    DAgger, residual, the evaluation's planner); ``env``: the environment of training,
    evaluation and demonstrations (its ``task.terrain_weights`` are replaced by the kinds
    drawn: ``train_terrains``, or one evaluation kind at a time; its ``horizon`` is the
    episode length).
    """

    algo: str = "td3"
    warmstart: str = "bc+demos"
    timesteps: int = 10_000
    n_envs: int = 1
    seed: int = 0
    train_terrains: tuple[str, ...] = ("wide",)
    checkpoint_every: int = 2000
    residual_scale: float = 0.3
    td3_noise: float = 0.02
    td3_noise_steps: float = 1.0
    cost_penalty: float = 5.0
    constraint: str = "penalty"
    cost_budget: float = 0.05
    lagrange_lr: float = 10.0
    lagrange_update_episodes: int = 4
    lagrange_max: float = 100.0
    lagrange_cost_source: str = "training"
    lagrange_probe_episodes: int = 4
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    demos: DemoConfig = field(default_factory=DemoConfig)
    bc: BCConfig = field(default_factory=BCConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    env: EnvConfig = field(default_factory=EnvConfig)

    def __post_init__(self) -> None:
        from agents.algos import ALGOS, check_kwargs
        from agents.warmstart import get

        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}; allowed: {', '.join(ALGOS)}")
        get(self.warmstart, self.algo)
        int_min("timesteps", self.timesteps, 1, "a positive number of env steps")
        int_min("n_envs", self.n_envs, 1)
        int_min("seed", self.seed, 0)
        distinct_subset("train_terrains", self.train_terrains, (*TERRAIN_KINDS, *TRAIN_FAMILIES))
        if len(self.train_terrains) > 1 and set(self.train_terrains) & set(TRAIN_FAMILIES):
            raise ValueError(f"train_terrains={list(self.train_terrains)!r} is invalid: a family "
                             f"({', '.join(TRAIN_FAMILIES)}) is given on its own")
        int_min("checkpoint_every", self.checkpoint_every, 1)
        interval("residual_scale", self.residual_scale, 0.0, 2.0, lo_open=True)
        interval("td3_noise", self.td3_noise, 0.0, 1.0)
        interval("td3_noise_steps", self.td3_noise_steps, 1.0, 1000.0)
        nonneg("cost_penalty", self.cost_penalty)
        from agents.lagrangian import CONSTRAINTS, COST_SOURCES

        one_of("constraint", self.constraint, CONSTRAINTS)
        one_of("lagrange_cost_source", self.lagrange_cost_source, COST_SOURCES)
        int_min("lagrange_probe_episodes", self.lagrange_probe_episodes, 1)
        nonneg("cost_budget", self.cost_budget)
        positive("lagrange_lr", self.lagrange_lr)
        int_min("lagrange_update_episodes", self.lagrange_update_episodes, 1)
        nonneg("lagrange_max", self.lagrange_max)
        if self.lagrange_max < self.cost_penalty and self.constraint == "lagrangian":
            raise ValueError(f"lagrange_max={self.lagrange_max!r} is invalid: at least the "
                             f"initial multiplier cost_penalty={self.cost_penalty!r}")
        if not isinstance(self.algo_kwargs, Mapping):
            raise ValueError("algo_kwargs must be a mapping of SB3 constructor arguments")
        check_kwargs(self.algo, self.algo_kwargs)
        for name, cls in (("expert", ExpertConfig), ("env", EnvConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, not "
                                 f"{type(getattr(self, name)).__name__}")

    @property
    def held_out(self) -> tuple[str, ...]:
        """Evaluation kinds the agent does not train on."""
        from agents.envs import is_held_out

        return tuple(k for k in self.eval.terrains if is_held_out(k, self.train_terrains))


# --------------------------------------------------------------------- YAML
def load(path: str | Path | None) -> TrainConfig:
    """The configuration in YAML file ``path`` over the defaults (``ValueError`` naming a
    missing/unreadable file or a bad key); ``None``: the defaults."""
    return load_yaml(TrainConfig, path)


def dump(cfg: TrainConfig) -> str:
    """The resolved configuration as YAML (what a run folder's ``config.yaml`` holds)."""
    import yaml

    class _Dumper(yaml.SafeDumper):  # sections as blocks, lists on one line
        pass

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    return yaml.dump(to_dict(cfg), Dumper=_Dumper, sort_keys=False, width=100)


__all__ = [
    "BCConfig",
    "DemoConfig",
    "EvalConfig",
    "ExpertConfig",
    "TrainConfig",
    "dump",
    "from_mapping",
    "load",
    "merge",
    "to_dict",
]
