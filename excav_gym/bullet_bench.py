"""The raw PyBullet bound of the environment's speed: the robot and the heightfield alone.

:func:`raw_step_run` steps a :class:`~excav_gym.bullet_sim.BulletSim` like the
environment does (``substeps`` physics steps of 1/240 s per control step, random velocity
commands) with no soil model, observation or cost, and records what it did;
:func:`raw_step_bench` is its rate (``benchmarks/env_speed.py`` compares the environment
with it). Joint values in the URDF order (rad), commands of the four active joints (rad/s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from excav_gym.bullet_sim import BulletSim, TerrainGrid
from excav_gym.config import RobotConfig
from excav_gym.terrain import WORKSPACE

RECENTRE_EVERY = 150
"""Control steps between re-centrings of the joints (like an episode reset)."""


@dataclass(frozen=True)
class RawStepRun:
    """What :func:`raw_step_run` did: ``steps`` control steps of ``substeps`` physics steps
    in ``seconds`` (wall clock); per control step the velocity ``commands [steps, 4]``
    (rad/s) and the joint positions after it ``q [steps, 6]`` (rad); the joints started
    from ``q_home [6]`` (rad) and went back there every :data:`RECENTRE_EVERY` steps."""

    steps: int
    substeps: int
    seconds: float
    commands: np.ndarray
    q: np.ndarray
    q_home: np.ndarray

    @property
    def steps_per_s(self) -> float:
        """Control steps per second of wall-clock time."""
        return self.steps / self.seconds


def raw_step_run(
    robot: RobotConfig | None = None,
    grid: TerrainGrid | None = None,
    *,
    steps: int = 2000,
    substeps: int = 24,
    seed: int = 0,
    solver_iterations: int = 20,
    terrain_z: float = -0.05,
) -> RawStepRun:
    """Step the robot over flat terrain at ``terrain_z`` (m) on ``grid`` (default: the
    workspace grid) under commands uniform within the robot's ``vmax`` (rad/s), drawn
    from ``numpy.random.default_rng(seed)``."""
    robot = robot or RobotConfig()
    grid = grid or TerrainGrid.of(WORKSPACE)
    sim = BulletSim(robot, grid, solver_iterations=solver_iterations)
    try:
        sim.set_terrain(np.full(grid.shape, terrain_z))
        rng = np.random.default_rng(seed)
        vmax = np.asarray(robot.vmax)
        home = robot.full_q([0.0, -1.0, 1.7, -2.3])
        sim.reset_joints(home)
        commands, qs = [], []
        start = time.perf_counter()
        for k in range(steps):
            if k % RECENTRE_EVERY == 0:
                sim.reset_joints(home)
            command = rng.uniform(-1.0, 1.0, 4) * vmax
            sim.set_joint_velocities(command)
            sim.step(substeps)
            q, _ = sim.joint_states()
            commands.append(command)
            qs.append(q)
        seconds = time.perf_counter() - start
    finally:
        sim.close()
    return RawStepRun(
        steps=steps,
        substeps=substeps,
        seconds=seconds,
        commands=np.array(commands).reshape(steps, 4),
        q=np.array(qs).reshape(steps, 6),
        q_home=np.asarray(home, dtype=float),
    )


def raw_step_bench(robot: RobotConfig | None = None, grid: TerrainGrid | None = None,
                   **kw: Any) -> float:
    """The raw PyBullet bound (control steps per second) of :func:`raw_step_run` (same
    keyword arguments)."""
    return raw_step_run(robot, grid, **kw).steps_per_s
