"""The rules' Jacobians on curved terrain (issue 12: "the rule Jacobians hold the terrain
normal constant (exact only on planes)").

Every terrain is bilinear between grid nodes. Along a swing-0 digging plane (``r`` = world
``x``, ``y`` fixed: every task of the project) the slope ``dH/dr`` is therefore constant
inside a cell, so holding the normal constant *is* the exact derivative there; the normal
jumps at cell borders, where no derivative exists. These tests check that claim through
the whole chain the planner differentiates (tip ``p`` -> terrain query -> margins) by
finite differences on a mound, and show where it stops holding (a swung plane: the
bilinear cross term ``d2H/dxdy``).
"""

from __future__ import annotations

import numpy as np
import pytest

from excav_gym.config import RuleConfig
from excav_gym.plane import DigPlane
from excav_gym.rules import RULES, path_samples
from excav_gym.terrain_shapes import mound

# rules whose margins depend on the terrain through the tip position p
TERRAIN_RULES = ("rule1", "rule2", "rule3", "rule6")


def _margins(terrain, plane, p, t, h):
    z, slope = terrain.profile(plane, p[:, 0])
    s = path_samples(p, h, z, slope, t=t)
    return s, {n: RULES[n](s, RuleConfig(), True) for n in TERRAIN_RULES}


def _dig(terrain, plane, r0: float):
    """A 6-sample dig on the mound's flank: tips 1-3 cm below the surface, cell-interior
    abscissae (the 1 cm grid's nodes are at whole centimetres)."""
    r = r0 + np.array([0.0025, 0.0135, 0.0245, 0.0355, 0.0465, 0.0575])
    z, _ = terrain.profile(plane, r)
    p = np.stack([r, z - np.array([0.0, 0.01, 0.02, 0.03, 0.02, 0.0])], axis=1)
    t = np.diff(p, axis=0, prepend=p[:1] - [0.01, -0.005])
    ang = np.linspace(-2.2, -1.2, len(r))
    h = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return p, t, h


def _fd_dp(terrain, plane, p, t, h, name, eps=1e-6):
    """Central finite difference of rule ``name``'s margins w.r.t. every tip coordinate."""
    g0 = _margins(terrain, plane, p, t, h)[1][name].g
    out = np.zeros((g0.size, *p.shape))
    for i in range(p.shape[0]):
        for j in range(2):
            dp = np.zeros_like(p)
            dp[i, j] = eps
            gp = _margins(terrain, plane, p + dp, t, h)[1][name].g
            gm = _margins(terrain, plane, p - dp, t, h)[1][name].g
            out[:, i, j] = (gp - gm) / (2 * eps)
    return out


@pytest.fixture(scope="module")
def hill():
    return mound(0.03, 0.12, cy=0.109)


@pytest.mark.parametrize("name", TERRAIN_RULES)
def test_terrain_jacobians_exact_on_a_swing0_plane(hill, name):
    plane = DigPlane(0.0, 0.109)
    p, t, h = _dig(hill, plane, 0.60)
    _, res = _margins(hill, plane, p, t, h)
    _, slope = hill.profile(plane, p[:, 0])
    assert np.ptp(slope) > 0.05  # the mound's flank: the normal does vary along the dig
    fd = _fd_dp(hill, plane, p, t, h, name)
    np.testing.assert_allclose(res[name].dp, fd, atol=1e-8)


def test_swung_plane_has_the_cross_term(hill):
    """On a plane at swing 0.4 rad the slope along ``r`` changes inside a cell
    (``2 sin cos d2H/dxdy``): the constant-normal Jacobian of the entry cone (rule 2) misses
    that term, measured here so that a change of the claim shows."""
    plane = DigPlane(0.4, -0.156)  # crosses the mound near (0.66, 0.109)
    p, t, h = _dig(hill, plane, 0.62)
    fd = _fd_dp(hill, plane, p, t, h, "rule2")
    _, res = _margins(hill, plane, p, t, h)
    assert np.all(res["rule2"].dp == 0.0)
    assert np.max(np.abs(fd)) > 1e-3
