"""Agents for excav-gym: the planner as expert, demonstrations, warm-started SB3
training (``train.py``) and planner-versus-policy evaluation.

Modules (one job each): :mod:`~agents.expert` (planner + tracking controller as a
policy), :mod:`~agents.reference` (joint paths and controllers), :mod:`~agents.demos`
(parallel collection, atomic ``.npz``), :mod:`~agents.bc` (behaviour cloning),
:mod:`~agents.dagger` (DAgger with the expert as oracle), :mod:`~agents.residual`
(residual-action wrapper), :mod:`~agents.warmstart` (the warm-start registry),
:mod:`~agents.algos` (SB3 algorithms and defaults), :mod:`~agents.envs` (env
factories), :mod:`~agents.config` (typed YAML config), :mod:`~agents.checkpoints`
(atomic checkpoints), :mod:`~agents.callbacks` (progress, checkpoints, learning curve,
BC regulariser), :mod:`~agents.train` (one run), :mod:`~agents.inference` (numpy copy of a policy for
deployment-speed decisions), :mod:`~agents.evaluate` (tables),
:mod:`~agents.plots` (figures), :mod:`~agents.cli` (``train.py``'s command line).
"""
