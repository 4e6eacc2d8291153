"""BLAS/OpenMP threads of solving processes (planners.threads): one by default."""

from __future__ import annotations

import numpy as np  # noqa: F401  (its BLAS is the pool to limit)
import pytest
import scipy.optimize  # noqa: F401
from threadpoolctl import threadpool_info

from planners.threads import ENV_VAR, parse_threads, solver_threads


def _blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_parse_threads(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert parse_threads(None) == 1
    monkeypatch.setenv(ENV_VAR, "3")
    assert parse_threads(None) == 3
    monkeypatch.setenv(ENV_VAR, "all")
    assert parse_threads(None) is None
    assert parse_threads("2") == 2 and parse_threads(4) == 4
    assert parse_threads("0") is None and parse_threads(0) is None
    for bad in ("many", "-1", "1.5"):
        with pytest.raises(ValueError, match="threads") as err:
            parse_threads(bad)
        assert "\n" not in str(err.value)


def test_solver_threads_limits_blas_inside_and_restores(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    before = _blas_threads()
    assert before, "numpy/scipy load a BLAS"
    with solver_threads():
        assert set(_blas_threads()) == {1}
    assert _blas_threads() == before
    monkeypatch.setenv(ENV_VAR, "0")  # the user asks for no limit
    with solver_threads():
        assert _blas_threads() == before
