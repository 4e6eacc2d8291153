"""``python -m planners reproduce [--quick] [--out DIR]``: the paper's experiments, like for like.

Writes under ``DIR`` (default ``docs/results/paper/``), each as JSON and Markdown:

* ``table1``: Table I made fair -- the three-phase grid widened until its optimum is inside
  every axis, then refined continuously (:mod:`~planners.reproduce.table1`), the same
  ``K_bf`` band as the one-stage method, the paper's squared length and the joint arc
  length;
* ``table2``: Table II with ablations (``two-stage``, ``two-stage-length``, ``one-stage``,
  ``one-stage-warm``; :mod:`~planners.reproduce.table2`) on the same conditions, seeds,
  band and dense check, fallbacks counted apart; and the same with a narrow band (0.05);
* ``sensitivity``: both tables' mean ratios at rule cone widths 60 / 75 / 90 deg;
* ``kbf_soil`` (+ ``kbf_soil.png``): Section V-A, requested ``K_bf`` against the soil held
  after executing the plan in ``ExcavGym/UR5Dig-v0`` (:mod:`agents.kbf_soil`, imported
  lazily in the worker processes), and the paper's four findings with their statistics
  (:mod:`~planners.reproduce.kbf_stats`).

Modules: ``config`` (what runs), ``run`` (the process pool), ``table1``, ``table2``,
``aggregate`` and ``kbf_stats`` (pure aggregation), ``report`` (files), ``cli``.
"""
