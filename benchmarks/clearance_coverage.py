"""How well the clearance spheres cover the arm's links (a check, not a timing).

Usage (from the repository root)::

    python benchmarks/clearance_coverage.py [--poses 3000] [--seed 0] [--out FILE.json]

Draws ``--poses`` joint configurations (boom, stick, bucket uniform within their limits,
swing 0) whose bucket tip lies in the digging workspace (r in [0.3, 0.95] m, z in
[-0.2, 0.1] m), and for each link of the forearm and the wrist measures its true lowest
point (PyBullet's closest points to a plane far below) against the lowest bottom of the
planner's and env's clearance spheres (``excav_gym.kinematics.CLEARANCE_FRAMES``). A
positive "reach below" means that link can touch a flat soil surface while every sphere is
still clear of it, the case the env then ends as ``arm_contact``. Prints a table; writes
JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

LINKS = ("forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
WORKSPACE = {"r": (0.3, 0.95), "z": (-0.2, 0.1)}
"""Tip positions (m, in the digging plane) of the drawn poses."""


def measure(poses: int, seed: int) -> dict:
    """Per link: the largest reach below the spheres (m) and the pose where it happens."""
    import pybullet as p

    from excav_gym.config import JOINT_NAMES
    from excav_gym.kinematics import Kinematics

    kin = Kinematics()
    arm = kin.planar_arm()
    cid = p.connect(p.DIRECT)
    try:
        rid = p.loadURDF(kin.urdf, useFixedBase=True, physicsClientId=cid)
        info = [p.getJointInfo(rid, i, physicsClientId=cid) for i in range(p.getNumJoints(rid, physicsClientId=cid))]
        joint = {j[1].decode(): j[0] for j in info}
        link = {j[12].decode(): j[0] for j in info}
        box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[3, 3, 0.1], physicsClientId=cid)
        floor_z = -0.5
        ground = p.createMultiBody(0, box, basePosition=[0, 0, floor_z - 0.1], physicsClientId=cid)
        rng = np.random.default_rng(seed)
        lo = np.array(kin.robot.position_lower[1:4])
        hi = np.array(kin.robot.position_upper[1:4])
        worst = {name: {"reach_below_m": -np.inf} for name in LINKS}
        n = 0
        while n < poses:
            q4 = np.concatenate([[0.0], rng.uniform(lo, hi)])
            r, z = arm.point_rz(q4, arm.tip)
            if not (WORKSPACE["r"][0] < r < WORKSPACE["r"][1]
                    and WORKSPACE["z"][0] < z < WORKSPACE["z"][1]):
                continue
            n += 1
            full = kin.robot.full_q(q4)
            for j, name in enumerate(JOINT_NAMES):
                p.resetJointState(rid, joint[name], full[j], physicsClientId=cid)
            spheres = min(arm.point_rz(q4, pt)[1] - pt.radius for pt in arm.points)
            for name in LINKS:
                d = min(c[8] for c in p.getClosestPoints(rid, ground, 2.0, linkIndexA=link[name],
                                                         physicsClientId=cid))
                below = spheres - (floor_z + d)
                if below > worst[name]["reach_below_m"]:
                    worst[name] = {"reach_below_m": float(below), "q": q4[1:].round(4).tolist(),
                                   "link_lowest_z": float(floor_z + d),
                                   "spheres_lowest_z": float(spheres)}
    finally:
        p.disconnect(cid)
    return {"poses": poses, "seed": seed, "workspace": WORKSPACE, "links": worst}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    if a.poses < 1:
        ap.error(f"--poses {a.poses} is invalid: it must be >= 1")
    res = measure(a.poses, a.seed)
    print(f"{a.poses} poses, tip in r {WORKSPACE['r']} m, z {WORKSPACE['z']} m")
    print("| link | reaches below the lowest sphere bottom (m) | at boom, stick, bucket (rad) |")
    print("|---|---|---|")
    for name, w in res["links"].items():
        print(f"| {name} | {w['reach_below_m']:+.4f} | {w['q']} |")
    if a.out is not None:
        from excav_gym.fileio import write_json_atomic

        write_json_atomic(a.out, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
