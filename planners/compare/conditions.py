"""The paper's comparison conditions, the run configuration and the paper's own numbers.

Conditions: entry points ``(x, z)`` (m) on flat terrain at height ``z`` times desired
fill factors ``K_bf`` (requested as the range ``(K, K + kbf_width)``), row-major as in the
paper's tables. The paper's Tables I and II are transcribed in
``planners/data/paper_tables.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any

POSITIONS: tuple[tuple[float, float], ...] = ((0.6, 0.0), (0.8, 0.0), (0.6, -0.1), (0.8, -0.1))
"""The paper's entry points ``(x, z)`` (m), in the order of its tables' columns."""
KBFS: tuple[float, ...] = (1.0, 2.0, 3.0)
"""The paper's desired fill factors, in the order of its tables' rows."""

BASELINE = {1: "three-phase", 2: "two-stage"}
OBJECTIVE = {1: "length", 2: "time"}
METRIC = {1: "joint_length", 2: "duration"}

TARGETS = {
    1: {"length_ratio": 0.45},
    2: {"mean_ratio": 0.82, "min_ratio": 0.84, "std_ratio": 1.0},
}
"""Targets the brief asks to report against (ratios one-stage / baseline, at most)."""


@dataclass(frozen=True)
class Condition:
    x: float
    z: float
    kbf: float

    @property
    def name(self) -> str:
        return f"x{self.x:g}_z{self.z:g}_k{self.kbf:g}"

    @property
    def terrain(self) -> str:
        return f"flat:{self.z:g}"

    @property
    def row(self) -> int:
        return KBFS.index(self.kbf)

    @property
    def col(self) -> int:
        return POSITIONS.index((self.x, self.z))


CONDITIONS: tuple[Condition, ...] = tuple(Condition(x, z, k) for k in KBFS for x, z in POSITIONS)
"""The 12 conditions, row-major as in the paper's tables."""


def parse_condition(text: str) -> Condition:
    """``x0.8_z0_k3`` or ``0.8,0,3`` -> the matching paper condition (``ValueError`` if none)."""
    t = text.strip()
    for c in CONDITIONS:
        if t == c.name:
            return c
    try:
        x, z, k = (float(v) for v in t.split(","))
    except ValueError:
        raise ValueError(
            f"condition {text!r} is invalid: expected NAME (e.g. x0.8_z0_k3) or X,Z,K; "
            f"allowed names: {', '.join(c.name for c in CONDITIONS)}"
        ) from None
    for c in CONDITIONS:
        if math.isclose(c.x, x) and math.isclose(c.z, z) and math.isclose(c.kbf, k):
            return c
    raise ValueError(f"condition {text!r} is not one of the paper's: "
                     f"{', '.join(c.name for c in CONDITIONS)}")


@dataclass(frozen=True)
class CompareConfig:
    """One comparison run (saved with its results; ``--resume`` matches on it)."""

    table: int
    starts: int = 5
    seed: int = 0
    kbf_width: float = 0.25
    vmax: float | None = None
    three_phase_grid: str = "default"
    max_iter: int | None = None

    def __post_init__(self) -> None:
        if self.table not in (1, 2):
            raise ValueError(f"table={self.table} is invalid; allowed: 1, 2")
        if self.starts < 1:
            raise ValueError(f"starts={self.starts} is invalid: it must be >= 1")
        if not self.kbf_width >= 0:
            raise ValueError(f"kbf_width={self.kbf_width} is invalid: it must be >= 0")
        from planners.baselines.three_phase import GRIDS

        if self.three_phase_grid not in GRIDS:
            raise ValueError(f"three_phase_grid={self.three_phase_grid!r} is unknown; "
                             f"allowed: {', '.join(GRIDS)}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def load_paper_tables() -> dict[str, Any]:
    """The paper's Tables I and II (``planners/data/paper_tables.json``)."""
    text = resources.files("planners").joinpath("data/paper_tables.json").read_text()
    return json.loads(text)


def paper_values(paper: dict[str, Any], table: int, cond: Condition) -> dict[str, Any]:
    """The paper's numbers for one condition, keyed by method."""
    r, c = cond.row, cond.col
    if table == 1:
        t = paper["table1"]
        return {m: t[m][r][c] for m in ("three-phase", "one-stage")}
    t = paper["table2"]
    return {m: {k: t[m][k][r][c] for k in ("min", "mean", "std")} for m in ("two-stage", "one-stage")}
