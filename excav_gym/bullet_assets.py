"""Files the PyBullet world loads: the rendering copy of the robot URDF (no ``pybullet``).

The description's STL meshes carry zero facet normals, which PyBullet's TinyRenderer
draws black. :func:`visual_urdf` writes a copy of the URDF whose ``<visual>`` meshes are
copies with the normals computed from the vertices (:func:`_stl_with_normals`); the
collision geometry, and so the physics, is unchanged. Every file goes through
:mod:`excav_gym.fileio` (atomic writes).
"""

from __future__ import annotations

import functools
import hashlib
import re
from pathlib import Path

import numpy as np

from excav_gym.fileio import write_bytes_atomic, write_text_atomic


def _stl_with_normals(src: Path, folder: Path) -> Path:
    """A copy of the binary STL ``src`` with its facet normals computed from the
    vertices (written once into ``folder``)."""
    data = src.read_bytes()
    digest = hashlib.sha1(data).hexdigest()[:12]
    dst = folder / f"{src.stem}_{digest}.stl"
    if dst.exists():
        return dst
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    tri = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    if len(data) != 84 + 50 * n:
        return src  # ASCII or odd file: leave it alone
    facets = np.frombuffer(data, dtype=tri, count=n, offset=84).copy()
    v = facets["v"].astype(np.float64)
    nrm = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    facets["n"] = nrm
    return write_bytes_atomic(dst, data[:84] + facets.tobytes())


@functools.lru_cache(maxsize=16)
def visual_urdf(path: str) -> str:
    """``path`` with each ``<visual>`` STL mesh replaced by a copy whose facet normals are
    computed from its vertices (files written once, next to ``path``). The description's
    STLs carry zero normals, which the TinyRenderer draws black; the collision geometry,
    and so the physics, is unchanged."""
    src = Path(path)
    text = src.read_text()
    folder = src.parent / "meshes"

    def swap(block: re.Match) -> str:
        def mesh(m: re.Match) -> str:
            p = Path(m.group(1))
            return f'filename="{_stl_with_normals(p, folder)}"' if p.is_file() else m.group(0)

        return re.sub(r'filename="([^"]+\.stl)"', mesh, block.group(0))

    out = re.sub(r"<visual>.*?</visual>", swap, text, flags=re.S)
    if out == text:
        return str(src)
    dst = src.with_name(src.stem + "_visual.urdf")
    if not dst.exists() or dst.read_text() != out:
        write_text_atomic(dst, out)
    return str(dst)
