"""The heightmap soil model: :class:`SoilModel` (see :mod:`excav_gym.soil` for the physics)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from excav_gym.config import BucketGeometry
from excav_gym.heightmap import Heightmap
from excav_gym.plane import DigPlane
from excav_gym.soil.capacity import capacity_table
from excav_gym.soil.fee import bucket_force, fee_table
from excav_gym.soil.params import SoilParams
from excav_gym.soil.query import NodeQuery
from excav_gym.validate import is_finite

_PUSH_TOL = 1e-6  # |t . n_int| below this counts as edge-first (pure penetration)
_RELAX_RATE = 0.25  # share of a neighbour pair's excess difference moved per axis and step
_RELAX_PERIOD = 1.0 / 60.0  # s: the window relaxes at most this often (steps are ~1/240 s)
_AHEAD_CELLS = 5  # window margin (cells) ahead of the bucket, where displaced soil piles


@dataclass(frozen=True)
class SoilStep:
    """What one :meth:`SoilModel.step` did (volumes in m^3 this step, force in N, world)."""

    cut_volume: float
    collected_volume: float
    displaced_volume: float
    spilled_volume: float
    held_volume: float
    force: np.ndarray
    held_mass: float
    pushing: bool
    depth: float = 0.0
    """Depth (m) of the tip below the soil surface (0 when above)."""
    capacity: float = 0.0
    """Holding capacity (m^3) at this step's heading."""


def _vec3(name: str, v: Any) -> tuple[float, float, float]:
    """Three floats from a 3-vector (fast path for the per-step inputs)."""
    try:
        if len(v) != 3:
            raise TypeError
        x, y, z = float(v[0]), float(v[1]), float(v[2])
    except (TypeError, ValueError):
        raise ValueError(f"{name}={v!r} is invalid: a 3-vector (world frame) is required") from None
    if not math.isfinite(x + y + z):
        raise ValueError(f"{name}={v!r} is invalid: its entries must be finite")
    return x, y, z


class SoilModel:
    """Mutable heightmap soil around a bucket; see :mod:`excav_gym.soil` for the physics.

    ``heights`` is the model's own ``[nx, ny]`` copy (m, world ``z``), changed in place by
    :meth:`step` (a new array after :meth:`reset`); ``held_volume`` (m^3) is the soil in
    the bucket. :meth:`dirty_region` tells which cells changed (for a PyBullet
    heightfield update). ``total_volume()`` is conserved by every method but ``reset``.
    """

    heights: np.ndarray
    held_volume: float

    def __init__(
        self, heightmap: Heightmap, bucket: BucketGeometry, params: SoilParams | None = None
    ) -> None:
        self.bucket = bucket
        self.params = params if params is not None else SoilParams()
        self._initial = heightmap
        self.reset(heightmap, self.params)

    # ----------------------------------------------------------------- state
    def reset(
        self,
        heightmap: Heightmap | None = None,
        params: SoilParams | None = None,
        held_volume: float = 0.0,
    ) -> None:
        """Restore the terrain (``heightmap``, else the one given at construction) and the
        bucket (empty, or holding ``held_volume`` m^3); ``params`` replaces the soil."""
        hm = heightmap if heightmap is not None else self._initial
        h = np.array(hm.heights, dtype=np.float64, copy=True)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2 or not np.all(np.isfinite(h)):
            raise ValueError(
                f"heights of shape {h.shape} is invalid: finite [nx, ny] with nx, ny >= 2"
            )
        if not (is_finite(held_volume) and held_volume >= 0):
            raise ValueError(f"held_volume={held_volume!r} is invalid: finite and >= 0 (m^3)")
        if params is not None:
            self.params = params
        self._hm = hm
        self.heights = h
        # the undisturbed surface (the depth's reference, a frozen copy) and the live one
        self._reference = NodeQuery(h.copy(), hm.origin, hm.resolution, frozen=True)
        self._live = NodeQuery(h, hm.origin, hm.resolution)
        self._hmax = float(h.max())  # upper bound of the heights (early exit in the air)
        self.held_volume = float(held_volume)
        self.resolution = float(hm.resolution)
        self.origin = (float(hm.origin[0]), float(hm.origin[1]))
        self.cell_area = self.resolution * self.resolution
        self.xs = self.origin[0] + self.resolution * np.arange(h.shape[0])
        self.ys = self.origin[1] + self.resolution * np.arange(h.shape[1])
        b, p = self.bucket, self.params
        self._cap_table = capacity_table(b.plate_length, b.back_height, p.repose_angle)
        self._relax_drop = self.resolution * math.tan(p.repose_angle)
        # radius (m) of a repose-angle cone holding a full bucket: where spills land
        cone_r = (3.0 * b.volume / (math.pi * math.tan(p.repose_angle))) ** (1.0 / 3.0)
        self._spill_radius = max(cone_r, 1.5 * self.resolution)
        self._fee = fee_table(p)  # built here, not in the first step
        self._relax_axis = 0
        self._relax_clock = 0.0
        self._dirty: list[int] | None = None

    def total_volume(self) -> float:
        """Terrain volume ``heights.sum() * cell_area`` plus held volume (m^3): conserved."""
        return float(self.heights.sum()) * self.cell_area + self.held_volume

    def terrain_volume(self) -> float:
        """Terrain volume ``heights.sum() * cell_area`` (m^3, relative to ``z = 0``)."""
        return float(self.heights.sum()) * self.cell_area

    @property
    def held_mass(self) -> float:
        """Mass of the held soil (kg)."""
        return self.held_volume * self.params.density

    def heightmap(self) -> Heightmap:
        """The current terrain as a new heightmap on the same grid (via ``with_heights``)."""
        return self._hm.with_heights(self.heights)

    def capacity(self, heading_angle: float) -> float:
        """Holding capacity (m^3) at heading angle ``atan2(h_z, h_r)`` (rad), interpolated."""
        table = self._cap_table
        x = (heading_angle + math.pi) / (2 * math.pi) % 1.0 * (len(table) - 1)
        k = min(int(x), len(table) - 2)
        f = x - k
        return self.bucket.volume * ((1.0 - f) * table[k] + f * table[k + 1])

    def dirty_region(self) -> tuple[int, int, int, int] | None:
        """Index box ``(i0, i1, j0, j1)`` (half-open) of the cells changed since the last
        call, or ``None`` when none changed; the call clears the record."""
        d, self._dirty = self._dirty, None
        return None if d is None else (d[0], d[1], d[2], d[3])

    def _mark(self, i0: int, i1: int, j0: int, j1: int) -> None:
        d = self._dirty
        if d is None:
            self._dirty = [i0, i1, j0, j1]
        else:
            d[0], d[1], d[2], d[3] = min(d[0], i0), max(d[1], i1), min(d[2], j0), max(d[3], j1)

    # ----------------------------------------------------------------- helpers
    def _deposit_at(self, volume: float, x: float, y: float) -> None:
        """Put ``volume`` m^3 on the grid cell nearest to world ``(x, y)`` (clamped)."""
        nx, ny = self.heights.shape
        i = min(max(int(round((x - self.origin[0]) / self.resolution)), 0), nx - 1)
        j = min(max(int(round((y - self.origin[1]) / self.resolution)), 0), ny - 1)
        self.heights[i, j] += volume / self.cell_area
        self._hmax = max(self._hmax, float(self.heights[i, j]))
        self._mark(i, i + 1, j, j + 1)

    def _deposit(self, w: np.ndarray, mask: np.ndarray, volume: float) -> bool:
        """Spread ``volume`` m^3 evenly over the cells ``w[mask]``; False if there are none."""
        count = int(np.count_nonzero(mask))
        if count == 0:
            return False
        np.add(w, volume / (count * self.cell_area), out=w, where=mask)
        return True

    def _deposit_cone(self, volume: float, x: float, y: float) -> None:
        """Put ``volume`` m^3 on the cells around world ``(x, y)`` as a cone.

        The cone's radius is that of a repose-angle heap of a full bucket, so spilling a
        whole bucket in pieces builds that heap; cells off the grid get nothing (the rest
        is scaled up), and the nearest cell takes it all when no cell is within reach.
        """
        rad = self._spill_radius
        res = self.resolution
        nx, ny = self.heights.shape
        x0, y0 = self.origin
        i0 = max(math.ceil((x - rad - x0) / res), 0)
        i1 = min(math.floor((x + rad - x0) / res) + 1, nx)
        j0 = max(math.ceil((y - rad - y0) / res), 0)
        j1 = min(math.floor((y + rad - y0) / res) + 1, ny)
        if i0 < i1 and j0 < j1:
            dx = self.xs[i0:i1, None] - x
            dy = self.ys[None, j0:j1] - y
            cone = np.maximum(rad - np.sqrt(dx * dx + dy * dy), 0.0)
            total = float(cone.sum())
            if total > 0.0:
                w = self.heights[i0:i1, j0:j1]
                w += cone * (volume / (total * self.cell_area))
                self._hmax = max(self._hmax, float(w.max()))
                self._mark(i0, i1, j0, j1)
                return
        self._deposit_at(volume, x, y)

    def _relax(self, w: np.ndarray, free: np.ndarray) -> None:
        """One explicit, volume-exact slumping step toward the repose slope.

        Between neighbours that are both ``free`` (not under the bucket), a quarter of the
        height difference beyond ``resolution * tan(repose)`` moves downhill; the step
        alternates between the ``x`` and ``y`` neighbours.
        """
        drop = self._relax_drop
        self._relax_axis ^= 1
        if self._relax_axis:
            w, free = w.T, free.T
        if w.shape[0] < 2:
            return
        d = w[1:] - w[:-1]
        m = np.minimum(np.maximum(d, -drop), drop)
        m -= d
        m *= free[1:] & free[:-1]
        m *= -_RELAX_RATE
        w[:-1] += m
        w[1:] -= m

    def settle(self, iterations: int = 50) -> None:
        """Relax the whole terrain toward the repose slope (``2 * iterations`` half-steps).

        The bucket is ignored: call it with the bucket out of the soil (e.g. between digs).
        """
        free = np.ones(self.heights.shape, dtype=bool)
        for _ in range(2 * int(iterations)):
            self._relax(self.heights, free)
        self._hmax = float(self.heights.max())
        self._mark(0, self.heights.shape[0], 0, self.heights.shape[1])

    # ----------------------------------------------------------------- step
    def step(self, tip: Any, heel: Any, normal: Any, tip_velocity: Any, dt: float) -> SoilStep:
        """Advance the soil by ``dt`` s with the bucket at ``tip`` and ``heel`` (m, world),
        its cutting edge along the digging plane's unit ``normal`` (world 3-vector,
        DigPlane.normal) and the tip moving at ``tip_velocity`` (m/s, world). Returns what
        happened (:class:`SoilStep`).
        """
        tx, ty, tz = _vec3("tip", tip)
        hx, hy, hz_ = _vec3("heel", heel)
        lx, ly, _ = _vec3("normal", normal)  # (lx, ly): across the cutting edge
        vx, vy, vz = _vec3("tip_velocity", tip_velocity)
        if not (is_finite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r} is invalid: it must be a finite number > 0 (s)")
        ln = math.hypot(lx, ly)
        if ln < 1e-9:
            raise ValueError(f"normal={normal!r} is invalid: it must have a horizontal part")
        lx, ly = lx / ln, ly / ln
        erx, ery = DigPlane.radial_of((lx, ly))  # e_r: the in-plane horizontal axis
        dr, dz = (tx - hx) * erx + (ty - hy) * ery, tz - hz_
        plate = math.hypot(dr, dz)
        if plate < 1e-9:
            raise ValueError("tip and heel coincide: the heading is undefined")
        hr, hz = dr / plate, dz / plate
        nr, nz = hz, -hr  # n_int in the plane
        vr = vx * erx + vy * ery
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        t_dot_n = (vr * nr + vz * nz) / speed if speed > 0.0 else 0.0
        res = self.resolution
        back = self.bucket.back_height
        self._relax_clock += dt

        # 1. spill what the current tilt cannot hold
        cap = self.capacity(math.atan2(hz, hr))
        spilled = max(self.held_volume - cap, 0.0)
        self.held_volume -= spilled

        # cross-section corners (r from the tip, world z): tip, heel, back top, front top
        cr = (0.0, -dr, -dr + back * nr, back * nr)
        cz = (tz, hz_, hz_ + back * nz, tz + back * nz)
        path = (-vr * dt, tz - vz * dt)  # the cutting edge one step ago
        r_min, r_max = min(*cr, path[0]), max(*cr, path[0])
        # "ahead" (horizontal): the motion, else where the tip points, else the robot
        if speed > 0.0 and abs(vr) > 0.2 * speed:
            sigma = 1.0 if vr > 0 else -1.0
        elif abs(hr) > 0.2:
            sigma = 1.0 if hr > 0 else -1.0
        else:
            sigma = -1.0
        front = r_max if sigma > 0 else -r_min

        # cutting depth: below the undisturbed surface at the tip, or a pile just ahead
        ahead_z = self._live.height(tx + sigma * res * erx, ty + sigma * res * ery)
        depth = max(self._reference.height(tx, ty), ahead_z) - tz
        heel_depth = -math.inf
        if t_dot_n < -_PUSH_TOL:
            heel_depth = self._reference.height(hx, hy) - hz_
        pushing = t_dot_n < -_PUSH_TOL and max(depth, heel_depth) > 0.0

        cut = collected = displaced = 0.0
        lowest = min(*cz, path[1])
        # early exit in the air: the global bound, then (tip not in the soil) the window's
        # own maximum, which on sloped terrain is far below the global one
        if lowest < self._hmax:
            win = self._window(tx, ty, erx, ery, lx, ly, r_min, r_max, sigma)
            if win is not None and (depth > 0.0 or lowest < self._window_max(win) + 1e-12):
                use_path = speed * dt > 0.25 * res and abs(path[0]) > 1e-12
                cut, collected, displaced = self._interact(
                    win,
                    (tx, ty, lx, ly, erx, ery),
                    cr,
                    cz,
                    path if use_path else None,
                    cap,
                    pushing,
                    sigma,
                    front,
                )
        if spilled > 0.0:  # after the cut, so the spilled soil stays where it fell
            self._deposit_cone(spilled, tx, ty)

        force = bucket_force(
            self._fee,
            self.params,
            self.bucket,
            depth,
            heel_depth,
            pushing,
            t_dot_n,
            speed,
            (vx, vy, vz),
            cr,
            cz,
            sigma,
        )
        return SoilStep(
            cut_volume=cut,
            collected_volume=collected,
            displaced_volume=displaced,
            spilled_volume=spilled,
            held_volume=self.held_volume,
            force=force,
            held_mass=self.held_volume * self.params.density,
            pushing=pushing,
            depth=max(depth, 0.0),
            capacity=cap,
        )

    def _window(
        self,
        tx: float,
        ty: float,
        erx: float,
        ery: float,
        lx: float,
        ly: float,
        r_min: float,
        r_max: float,
        sigma: float,
    ) -> tuple[int, int, int, int] | None:
        """Index box of the cells the bucket can touch this step, plus the deposit margin."""
        res = self.resolution
        ahead = (_AHEAD_CELLS + 1) * res
        r_lo = r_min - (ahead if sigma < 0 else 2.0 * res)
        r_hi = r_max + (ahead if sigma > 0 else 2.0 * res)
        half = 0.5 * self.bucket.width
        mx, my = half * abs(lx) + 2.0 * res, half * abs(ly) + 2.0 * res
        xa, xb = tx + r_lo * erx, tx + r_hi * erx
        ya, yb = ty + r_lo * ery, ty + r_hi * ery
        nx, ny = self.heights.shape
        x0, y0 = self.origin
        i0 = max(math.floor((min(xa, xb) - mx - x0) / res), 0)
        i1 = min(math.ceil((max(xa, xb) + mx - x0) / res) + 1, nx)
        j0 = max(math.floor((min(ya, yb) - my - y0) / res), 0)
        j1 = min(math.ceil((max(ya, yb) + my - y0) / res) + 1, ny)
        if i0 >= i1 or j0 >= j1:
            return None
        return i0, i1, j0, j1

    def _window_max(self, win: tuple[int, int, int, int]) -> float:
        """Highest node (m) in window ``win``: a bucket entirely above it cuts nothing.

        Exact early exit: the swept section's lower envelope never dips below its lowest
        corner (or the edge's previous position), so with all heights below it every cut
        is zero and :meth:`_interact` would change nothing (the ``1e-12`` m margin covers
        rounding in the envelope).
        """
        i0, i1, j0, j1 = win
        return float(self.heights[i0:i1, j0:j1].max())

    def _interact(
        self,
        win: tuple[int, int, int, int],
        frame: tuple[float, float, float, float, float, float],
        cr: tuple[float, ...],
        cz: tuple[float, ...],
        path: tuple[float, float] | None,
        cap: float,
        pushing: bool,
        sigma: float,
        front: float,
    ) -> tuple[float, float, float]:
        """Cut, collect or displace, deposit and relax on the cells of window ``win``.

        Returns the ``(cut, collected, displaced)`` volumes (m^3).
        """
        i0, i1, j0, j1 = win
        tx, ty, lx, ly, erx, ery = frame
        res = self.resolution
        half = 0.5 * self.bucket.width
        w = self.heights[i0:i1, j0:j1]
        dx = self.xs[i0:i1, None] - tx
        dy = self.ys[None, j0:j1] - ty
        rr = dx * erx + dy * ery  # in-plane offset of the cell centres from the tip (m)
        abs_s = np.abs(dx * lx + dy * ly)  # lateral offset from the tip (m)
        band = abs_s <= half
        zlow = self._envelope(rr, band, cr, cz, path)
        collected = displaced = 0.0
        excess = np.maximum(w - zlow, 0.0)
        cut = float(excess.sum()) * self.cell_area
        if cut > 0.0:
            w -= excess
            if pushing:
                displaced = cut
            else:
                collected = min(cut, max(cap - self.held_volume, 0.0))
                displaced = cut - collected
                self.held_volume += collected
        if displaced > 0.0:
            # the cells in a band two cells deep just ahead of the swept section
            ahead = (np.abs(rr - sigma * (front + res + 1e-9)) <= res) & (abs_s <= half + res)
            if not self._deposit(w, ahead, displaced):
                far = sigma * (front + res)
                self._deposit_at(displaced, tx + far * erx, ty + far * ery)
            if self._relax_clock >= _RELAX_PERIOD * (1.0 - 1e-9):
                self._relax_clock = 0.0
                self._relax(w, np.isinf(zlow))
            self._hmax = max(self._hmax, float(w.max()))
        if cut > 0.0:
            self._mark(i0, i1, j0, j1)
        return cut, collected, displaced

    @staticmethod
    def _envelope(
        rr: np.ndarray,
        band: np.ndarray,
        cr: tuple[float, ...],
        cz: tuple[float, ...],
        path: tuple[float, float] | None,
    ) -> np.ndarray:
        """Lowest ``z`` (m) of the swept cross-section above each cell (``inf`` off it).

        The rectangle (corners ``cr, cz``) is convex, so its lower boundary is the
        maximum of the two edge lines through its lowest corner, over its ``r`` range; the
        edge's path this step (``path -> tip``), when given, lowers it further.
        """
        k = cz.index(min(cz))
        rc, zc = cr[k], cz[k]
        zlow: Any = None
        for nb in (k - 1, (k + 1) % 4):
            span = cr[nb] - rc
            if abs(span) < 1e-12:
                continue  # a vertical edge adds nothing to the lower boundary
            slope = (cz[nb] - zc) / span
            line = rr * slope + (zc - rc * slope)
            zlow = line if zlow is None else np.maximum(zlow, line)
        if zlow is None:  # degenerate (zero-size) section
            zlow = np.full(rr.shape, zc)
        lo, hi = min(cr), max(cr)
        inside = band & (np.abs(rr - 0.5 * (lo + hi)) <= 0.5 * (hi - lo))
        zlow = np.where(inside, zlow, np.inf)
        if path is not None:
            pr, pz = path
            slope = (cz[0] - pz) / (0.0 - pr)
            on_path = band & (np.abs(rr - 0.5 * pr) <= 0.5 * abs(pr))
            zlow = np.minimum(zlow, np.where(on_path, rr * slope + cz[0], np.inf))
        return zlow
