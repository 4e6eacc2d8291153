"""How well the clearance spheres cover the arm's links (a check, not a timing).

Usage (from the repository root)::

    python benchmarks/clearance_coverage.py [--poses 3000] [--seed 0] [--out FILE.json]

Draws ``--poses`` joint configurations (boom, stick, bucket uniform within their limits,
swing 0) whose bucket tip lies in the digging workspace (r in [0.3, 0.95] m, z in
[-0.2, 0.1] m), and for each link of the forearm and the wrist measures its true lowest
point (PyBullet's closest points to a flat heightfield just below, through
``BulletSim.link_distances``) against the lowest bottom of the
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
FLOOR_GAP = 0.06
"""The test surface sits this far (m) below the spheres' lowest bottom; a link's reach below
the spheres is measured down to it and reported as at most ``-FLOOR_GAP`` above it."""


def measure(poses: int, seed: int) -> dict:
    """Per link: the largest reach below the spheres (m) and the pose where it happens."""
    from excav_gym.bullet_sim import BulletSim, TerrainGrid
    from excav_gym.kinematics import Kinematics
    from excav_gym.terrain import WORKSPACE as GRID

    kin = Kinematics()
    arm = kin.planar_arm()
    grid = GRID.template()
    sim = BulletSim(kin.robot, TerrainGrid(grid.heights.shape, grid.origin, grid.resolution))
    try:
        rng = np.random.default_rng(seed)
        lo = np.array(kin.robot.position_lower[1:4])
        hi = np.array(kin.robot.position_upper[1:4])
        # None: never within 2 FLOOR_GAP of the floor, i.e. always >= FLOOR_GAP above the spheres
        worst: dict = {name: {"reach_below_m": None, "q": None} for name in LINKS}
        n = skipped = 0
        while n < poses:
            q4 = np.concatenate([[0.0], rng.uniform(lo, hi)])
            r, z = arm.point_rz(q4, arm.tip)
            if not (WORKSPACE["r"][0] < r < WORKSPACE["r"][1]
                    and WORKSPACE["z"][0] < z < WORKSPACE["z"][1]):
                continue
            n += 1
            sim.reset_joints(q4)
            spheres = min(arm.point_rz(q4, pt)[1] - pt.radius for pt in arm.points)
            # a flat heightfield FLOOR_GAP below the spheres (closest-point queries are cheap
            # only over short distances): a link above FLOOR_GAP + ... reports the cap
            sim.set_terrain(np.full(grid.heights.shape, spheres - FLOOR_GAP))
            for name, (d, on_link, normal) in sim.link_distances(LINKS, 2 * FLOOR_GAP).items():
                if on_link is None:
                    continue  # more than 2 FLOOR_GAP above the floor: far above the spheres
                if d <= 0.0 or abs(normal[2]) < 0.999:
                    skipped += 1  # in the (clipped) floor, or nearest to the grid's edge
                    continue
                low = float(on_link[2])  # the point nearest a flat floor is the lowest
                below = spheres - low
                if worst[name]["reach_below_m"] is None or below > worst[name]["reach_below_m"]:
                    worst[name] = {"reach_below_m": float(below), "q": q4[1:].round(4).tolist(),
                                   "link_lowest_z": low,
                                   "spheres_lowest_z": float(spheres)}
    finally:
        sim.close()
    return {"poses": poses, "seed": seed, "workspace": WORKSPACE, "links": worst,
            "skipped_link_queries": skipped}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    if a.poses < 1:
        ap.error(f"--poses {a.poses} is invalid: it must be >= 1")
    res = measure(a.poses, a.seed)
    print(f"{a.poses} poses, tip in r {WORKSPACE['r']} m, z {WORKSPACE['z']} m; "
          f"{res['skipped_link_queries']} link queries skipped (in the clipped floor or nearest the grid edge)")
    print("| link | reaches below the lowest sphere bottom (m) | at boom, stick, bucket (rad) |")
    print("|---|---|---|")
    for name, w in res["links"].items():
        r = w["reach_below_m"]
        reach = f"{r:+.4f}" if r is not None else f"<= {-FLOOR_GAP:+.2f}"
        print(f"| {name} | {reach} | {w['q']} |")
    if a.out is not None:
        from excav_gym.fileio import write_json_atomic

        write_json_atomic(a.out, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
