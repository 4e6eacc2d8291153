"""excav-gym: learning and planning autonomous excavation with a UR5 + bucket.

Importing the package registers the Gymnasium environment ids (``ExcavGym/UR5Dig-v0``).
The domain core (terrain, plane, swept volume, rules, kinematics) is importable without
PyBullet.
"""

__version__ = "0.1.0"
