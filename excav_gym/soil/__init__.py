"""Heightmap soil: cutting, collection, pushing, spilling and cutting resistance (numpy).

Frame: the world frame (UR5 base): ``x`` forward away from the robot, ``y`` to the
robot's left, ``z`` up. Metres, seconds, kilograms, newtons. The terrain is a
:class:`~excav_gym.heightmap.Heightmap` grid of nodes; node ``[i, j]`` stands for a square
cell of area ``resolution**2`` centred on it, so the terrain volume is
``heights.sum() * cell_area`` (relative to ``z = 0``).

The bucket is described at every step by its tip (centre of the cutting edge), its heel
(centre of the rear edge of the bottom plate), the plane's unit ``normal`` (along the
cutting edge, pointing to the robot's left as :attr:`excav_gym.plane.DigPlane.normal`)
and the tip velocity. In the digging plane ``(r, z)`` (``e_r = normal x z``,
:meth:`excav_gym.plane.DigPlane.radial_of`) the heading is
``h = (tip - heel)/|tip - heel|`` and the plate's interior normal ``n_int = (h_z, -h_r)``
(docs/design.md section 1). The bucket's
cross-section is the rectangle with corners heel, tip, ``tip + H n_int`` and
``heel + H n_int`` (``H`` = back-plate height): bottom plate heel-tip, back plate at the
heel, open top and front.

Each :meth:`SoilModel.step` does, on a small window of cells around the bucket only
(vectorised, no Python loop over cells):

1. **Spill.** The holding capacity depends on the heading angle only
   (:func:`capacity_fraction`: walls must support the soil, whose free surface may not
   be steeper than the repose angle from either rim); held soil above it falls on the
   cells under the tip, spread as a cone as wide as a full bucket's repose heap.
2. **Cut.** Cells within the bucket width whose centres lie under the bucket's
   cross-section (or, for steps longer than a quarter cell, under the cutting edge's
   path ``tip - v dt -> tip``) are cut down to the lower envelope of that shape.
3. **Collect or push.** Edge-first motion (``t . n_int >= 0``) collects the cut soil up to
   the capacity; the excess, and all of it when the underside or back presses the soil
   (``t . n_int < 0`` below the surface: ``pushing``), is deposited evenly on the cells
   of a band two cells deep just ahead of the bucket (horizontal direction of motion;
   of the tip when the motion is nearly vertical), or on the nearest grid cell when that
   band is outside the grid.
4. **Relax.** Where soil was deposited, the window (less the cells under the bucket)
   slumps toward the repose slope by one explicit, volume-exact half-step (``x`` and
   ``y`` neighbours alternately, at most every 1/60 s); :meth:`SoilModel.settle` relaxes
   the whole map.
5. **Resist.** The cutting force is the Fundamental Earthmoving Equation with McKyes's
   wedge factors (:func:`fee_force`) at the tip's depth below the undisturbed surface
   (or a pile just ahead); pressing with the underside adds a bearing-capacity term
   (:func:`bearing_pressure`). The force opposes the tip velocity.

Terrain volume plus held volume is conserved to rounding: every removal is deposited.
The depth reference is the terrain at :meth:`SoilModel.reset`, so a second pass over a
trench in the same episode overestimates the depth there.

Modules: :mod:`~excav_gym.soil.params` (soil parameters and their randomisation),
:mod:`~excav_gym.soil.capacity` (holding capacity per heading),
:mod:`~excav_gym.soil.fee` (cutting resistance tables and the bucket force),
:mod:`~excav_gym.soil.query` (the model's terrain query) and
:mod:`~excav_gym.soil.model` (:class:`SoilModel`). The public names are re-exported here.
"""

from excav_gym.soil.capacity import capacity_fraction
from excav_gym.soil.fee import bearing_pressure, fee_force, mckyes_factors
from excav_gym.soil.model import SoilModel, SoilStep
from excav_gym.soil.params import GRAVITY, SoilParams, SoilRandomization

__all__ = [
    "GRAVITY",
    "SoilModel",
    "SoilParams",
    "SoilRandomization",
    "SoilStep",
    "bearing_pressure",
    "capacity_fraction",
    "fee_force",
    "mckyes_factors",
]
