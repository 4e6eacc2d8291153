"""Scripted bucket motions for the environment tests: a valid scoop and a push.

Paths are hand-designed in the digging plane (swing 0), turned into joint knots with
``PlanarArm.ik``, time-scaled so that no joint exceeds ``frac * vmax``, sampled at the
control rate and tracked with normalised velocity actions ``(q_next - q) / dt / vmax``.
"""

from __future__ import annotations

import math

import numpy as np


def _walk(r: float, z: float, heading_deg: float, segments, ds: float = 0.002):
    """Dense ``(r, z, heading)`` along segments ``(length, t0, t1, off0, off1)``: the
    translation angle turns from ``t0`` to ``t1`` deg and the heading is the translation
    angle plus an offset going from ``off0`` to ``off1`` deg."""
    out = [(r, z, math.radians(heading_deg))]
    for length, a, b, oa, ob in segments:
        n = max(1, int(round(length / ds)))
        for k in range(n):
            f = (k + 0.5) / n
            th = a + (b - a) * f
            r += length / n * math.cos(math.radians(th))
            z += length / n * math.sin(math.radians(th))
            out.append((r, z, math.radians(th + oa + (ob - oa) * f)))
    return out


def scoop_waypoints(r_entry: float, surface: float, depth: float = 0.04, clear: float = 0.03):
    """A valid dig entering the surface at ``r_entry``: penetrate at -145 deg, drag while
    turning to -180 deg, curl up to -265 deg, lift. The heading stays counter-clockwise
    of the translation (rule 5), 10 deg while cutting, opening to 45 deg on the way up
    so that the wrist clears the soil while the bucket comes out heading up (rule 7)."""
    k = math.sin(math.radians(35.0))
    segments = [
        (clear / k, -145, -145, 10, 10),
        (depth / k, -145, -145, 10, 10),
        (0.06, -145, -180, 10, 10),
        (0.07 * math.radians(85.0), -180, -265, 10, 45),
        (0.06, -265, -265, 45, 45),
    ]
    r0 = r_entry + clear / math.tan(math.radians(35.0))
    return _walk(r0, surface + clear, -135.0, segments)


def push_waypoints(r: float, surface: float, depth: float = 0.03, clear: float = 0.02):
    """The plate held flat (heading -180 deg, tip toward the robot) moving straight down:
    the underside presses the soil (a rule 5 violation)."""
    return _walk(r, surface + clear, -180.0, [(clear + depth, -90, -90, -90, -90)])


def joint_knots(arm, waypoints, vmax, dt: float, frac: float = 0.6) -> np.ndarray:
    """Joint positions ``[k, 4]`` at the control rate along the waypoints (swing 0)."""
    qs = [arm.ik(*waypoints[0], 0.0)]
    for w in waypoints[1:]:
        qs.append(arm.ik(*w, 0.0, near=qs[-1]))
    qs = np.array(qs)
    seg = np.max(np.abs(np.diff(qs, axis=0)) / (frac * np.asarray(vmax)), axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg)])
    tk = np.arange(0.0, t[-1] + dt, dt)
    return np.stack([np.interp(tk, t, qs[:, j]) for j in range(4)], axis=1)


def track(env, knots, seed: int = 0):
    """Reset ``env`` (a ``UR5DigEnv``) with the arm on ``knots[0]`` and follow the knots.

    Returns ``(rewards, infos)`` of the steps taken (stops on termination).
    """
    env.reset(seed=seed, options={"q0": knots[0]})
    vmax = np.asarray(env.cfg.robot.vmax)
    rewards, infos = [], []
    for k in range(1, len(knots)):
        q = env.sim.joint_states()[0][:4]
        action = np.clip((knots[k] - q) / env.cfg.dt / vmax, -1.0, 1.0)
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return rewards, infos
