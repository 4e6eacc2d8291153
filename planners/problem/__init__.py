"""The planning problem every method shares: setting, decision layout, samples,
constraints, the optimizer's program and the dense check.

Modules (each imports only the ones before it, never this package)::

    setting      Setting, make_setting (optimizer margins), check_setting (none)
    layout       Layout: the decision vector x = [Q, dt]
    samples      sample placement; Evaluation (optimizer, d/dx) and DenseSamples (check)
    constraints  every constraint once: Constraint.margins -> rows / violation
    nlp          Problem: cached evaluations and stacked rows for SLSQP
    check        DenseCheck, check_samples, dense_check (judges every method)
    refine       violating_fractions: where the dense check fails, as optimizer samples
    outcome      result_from, no_trajectory, request_summary (PlanResult assembly)
    moving_box   SLSQP's kernel in a moving box, one BFGS matrix per segment (not re-exported)
    solve        optimise: SLSQP / trust region (imports SciPy's optimizer; not re-exported)
"""

from planners.problem.check import DenseCheck, check_samples, dense_check
from planners.problem.constraints import (
    CONSTRAINTS,
    LIMIT_RTOL,
    RULE_TOL,
    Constraint,
    Margins,
    ks_min,
)
from planners.problem.layout import NJ, Layout
from planners.problem.nlp import Problem
from planners.problem.outcome import no_trajectory, request_summary, result_from
from planners.problem.samples import (
    DENSE_SAMPLES,
    END_TAU,
    DenseSamples,
    Evaluation,
    Samples,
    dense_times,
    optimizer_fractions,
)
from planners.problem.setting import Setting, check_setting, make_setting

__all__ = [
    "CONSTRAINTS", "DENSE_SAMPLES", "END_TAU", "LIMIT_RTOL", "NJ", "RULE_TOL", "Constraint",
    "DenseCheck", "DenseSamples", "Evaluation", "Layout", "Margins", "Problem", "Samples",
    "Setting", "check_samples", "check_setting", "dense_check", "dense_times", "ks_min",
    "make_setting", "no_trajectory", "optimizer_fractions", "request_summary", "result_from",
]
