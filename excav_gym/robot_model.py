"""The UR5 + bucket robot description: resolves the URDF template into a usable file.

The template ``assets/ur5_bucket.urdf.in`` is the UR5 of ``example-robot-data`` with its
mesh paths replaced by ``@UR_DESCRIPTION@`` and a ``@BUCKET@`` slot. :func:`urdf_path`
fills both (mesh folder of the installed ``example-robot-data``; bucket links built from
a :class:`BucketGeometry`) and writes the result to a cache folder, atomically.

Bucket frame (origin at the heel): ``x`` = heading (heel -> tip), ``z`` = the bottom
plate's interior normal ``n_int``, ``y = z x x`` (the robot's right in the digging plane).
The flange sits at ``heel + a*h + b*n_int`` with ``(a, b) = mount_offset``, facing into
the bucket, so the wrist stays above the bucket whether the heading points down (entry)
or up (exit).
"""

from __future__ import annotations

import hashlib
import os
import sys
import sysconfig
from functools import lru_cache
from pathlib import Path

import numpy as np

from excav_gym.config import BucketGeometry
from excav_gym.fileio import write_text_atomic

ASSETS = Path(__file__).resolve().parent / "assets"
TEMPLATE = ASSETS / "ur5_bucket.urdf.in"
TIP_FRAME = "bucket_tip"
HEEL_FRAME = "bucket_heel"
BUCKET_LINK = "bucket"
FLANGE_FRAME = "tool0"

# Bucket axes expressed in tool0 coordinates (columns x_b, y_b, z_b): x_b = tool y,
# y_b = tool x, z_b = -tool z. With wrist_2 = -pi/2, wrist_3 = 0, y_b is the world
# lateral pointing to the robot's right, so z_b = x_b turned clockwise in (r, z).
_R_TOOL_BUCKET = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def matrix_to_rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF ``rpy`` (rad; fixed axes x, y, z: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) of the
    rotation matrix ``r`` (the same angles as scipy's ``as_euler("xyz")``, without
    importing ``scipy.spatial``: ~1 s of every command line's start)."""
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0]))) + 0.0  # no -0.0
    if abs(r[2, 0]) < 1.0 - 1e-12:
        return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))
    return 0.0, pitch, float(np.arctan2(-r[0, 1], r[1, 1]))  # gimbal lock: roll folded in yaw


def ur_description_dir() -> Path:
    """Folder of the UR description shipped by ``example-robot-data`` (cmeel prefix)."""
    candidates = [
        Path(sysconfig.get_paths()["purelib"]),
        Path(sysconfig.get_paths()["platlib"]),
        # a venv with --system-site-packages finds the package in the base interpreter's
        *(Path(p) for p in sys.path if p.endswith("site-packages")),
    ]
    for base in candidates:
        d = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / "ur_description"
        if (d / "meshes" / "ur5").is_dir():
            return d
    raise FileNotFoundError(
        "example-robot-data's ur_description was not found under site-packages/cmeel.prefix; "
        "install it with `pip install example-robot-data`"
    )


def _fmt(v: np.ndarray | tuple[float, ...]) -> str:
    # shortest round-trip repr: rounding the bucket's rpy (pi, pi/2) to 9 digits tilted
    # the bucket by ~3e-9 rad out of the digging plane
    return " ".join(repr(float(x)) for x in v)


def _box(name: str, size: tuple[float, float, float], xyz: tuple[float, ...], rpy=(0, 0, 0)) -> str:
    geom = f'<geometry><box size="{_fmt(size)}"/></geometry>'
    origin = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
    return (
        f'    <visual name="{name}">{origin}{geom}'
        '<material name="bucket_steel"><color rgba="0.85 0.55 0.1 1"/></material></visual>\n'
        f'    <collision name="{name}">{origin}{geom}</collision>\n'
    )


def bucket_xml(bucket: BucketGeometry) -> str:
    """URDF links and joints of the bucket, its plates and the tip/heel frames."""
    L, w, hb, t = bucket.plate_length, bucket.width, bucket.back_height, bucket.plate_thickness
    a, b = bucket.mount_offset
    # heel position in tool0 coordinates: flange = heel + a*x_b + b*z_b.
    heel_in_tool = -(a * _R_TOOL_BUCKET[:, 0] + b * _R_TOOL_BUCKET[:, 2])
    rpy = matrix_to_rpy(_R_TOOL_BUCKET)
    brace_dx, brace_dz = a, b - hb
    brace_len = float(np.hypot(brace_dx, brace_dz))
    brace_pitch = -float(np.arctan2(brace_dz, brace_dx))
    shapes = (
        _box("bottom_plate", (L, w, t), (L / 2, 0, -t / 2))
        + _box("back_plate", (t, w, hb), (-t / 2, 0, hb / 2))
        + _box("side_plate_right", (L, t, hb), (L / 2, w / 2 + t / 2, hb / 2))
        + _box("side_plate_left", (L, t, hb), (L / 2, -w / 2 - t / 2, hb / 2))
        + _box("mount_brace", (brace_len, w / 2, t), (a / 2, 0, (b + hb) / 2), (0, brace_pitch, 0))
        + _box("mount_plate", (0.06, 0.06, t), (a, 0, b - t / 2))
    )
    m = bucket.mass
    ixx = m * (w**2 + hb**2) / 12
    iyy = m * (L**2 + hb**2) / 12
    izz = m * (L**2 + w**2) / 12
    frame = (
        '  <link name="{n}"><inertial><mass value="0"/><origin xyz="0 0 0"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>\n'
        '  <joint name="{n}_joint" type="fixed"><parent link="bucket"/><child link="{n}"/>'
        '<origin xyz="{xyz}" rpy="0 0 0"/></joint>\n'
    )
    return (
        f'  <joint name="bucket_mount_joint" type="fixed"><parent link="{FLANGE_FRAME}"/>'
        f'<child link="{BUCKET_LINK}"/><origin xyz="{_fmt(heel_in_tool)}" rpy="{_fmt(rpy)}"/></joint>\n'
        f'  <link name="{BUCKET_LINK}">\n'
        f'    <inertial><mass value="{m}"/><origin xyz="{_fmt((L / 2, 0, hb / 3))}"/>'
        f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/></inertial>\n'
        f"{shapes}  </link>\n"
        + frame.format(n=TIP_FRAME, xyz=_fmt((L, 0, 0)))
        + frame.format(n=HEEL_FRAME, xyz="0 0 0")
    )


def urdf_text(bucket: BucketGeometry | None = None) -> str:
    """The complete URDF (UR5 + bucket) with absolute mesh paths."""
    bucket = bucket or BucketGeometry()
    text = TEMPLATE.read_text()
    return text.replace("@UR_DESCRIPTION@", str(ur_description_dir())).replace(
        "@BUCKET@", bucket_xml(bucket)
    )


def _cache_dir() -> Path:
    root = os.environ.get("EXCAV_GYM_CACHE") or os.environ.get("XDG_CACHE_HOME")
    base = Path(root) if root else Path.home() / ".cache"
    return base / "excav_gym"


@lru_cache(maxsize=16)
def urdf_path(bucket: BucketGeometry | None = None) -> str:
    """Path of the resolved URDF for ``bucket`` (written once per geometry, atomically)."""
    text = urdf_text(bucket)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    folder = _cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"ur5_bucket_{digest}.urdf"
    if not path.exists():
        write_text_atomic(path, text)
    return str(path)
