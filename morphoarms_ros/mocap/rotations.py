"""Rotations for the mocap path.

Set-up work (an axis map and a roll/pitch/yaw turned into a matrix and a quaternion, the
handedness check) uses scipy.spatial.transform. The per-sample work stays three closed
forms on tuples: scipy's Rotation costs about 100 us per call on the Pi-class machines
this runs on, some 50 times a closed form, and the relay handles thousands of poses a
second (benchmarks/bench_trackers.py measures the relay path).
"""
from __future__ import annotations

import math
from typing import Sequence

from morphoarms_ros.mocap.samples import Quat, Vec3

Matrix = tuple[Vec3, Vec3, Vec3]


def euler_xyz_to_quaternion(rx: float, ry: float, rz: float) -> Quat:
    """Intrinsic X-Y'-Z'' Euler angles (R = Rx Ry Rz, as Vicon's EulerXYZ) -> (x, y, z, w),
    the product qx * qy * qz (equal to scipy's ``Rotation.from_euler("XYZ", ...)``).

    Non-finite angles give a NaN quaternion (so the sample counts as non-finite)."""
    if not (math.isfinite(rx) and math.isfinite(ry) and math.isfinite(rz)):
        return (math.nan, math.nan, math.nan, math.nan)
    cx, sx = math.cos(rx / 2), math.sin(rx / 2)
    cy, sy = math.cos(ry / 2), math.sin(ry / 2)
    cz, sz = math.cos(rz / 2), math.sin(rz / 2)
    return (sx * cy * cz + cx * sy * sz,
            cx * sy * cz - sx * cy * sz,
            cx * cy * sz + sx * sy * cz,
            cx * cy * cz - sx * sy * sz)


def quaternion_multiply(a: Quat, b: Quat) -> Quat:
    """The Hamilton product a * b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(m: Matrix, v: Sequence[float]) -> Vec3:
    x, y, z = v
    return (m[0][0] * x + m[0][1] * y + m[0][2] * z,
            m[1][0] * x + m[1][1] * y + m[1][2] * z,
            m[2][0] * x + m[2][1] * y + m[2][2] * z)


def rotate_back(m: Matrix, v: Sequence[float]) -> Vec3:
    """The transpose (inverse) of :func:`rotate`."""
    x, y, z = v
    return (m[0][0] * x + m[1][0] * y + m[2][0] * z,
            m[0][1] * x + m[1][1] * y + m[2][1] * z,
            m[0][2] * x + m[1][2] * y + m[2][2] * z)


def frame_rotation(axis_rows: Sequence[Sequence[float]], rotation_rpy_deg: Sequence[float]) -> tuple[Matrix, Quat]:
    """The rotation R = Rz(yaw) Ry(pitch) Rx(roll) . axis_rows as (matrix, quaternion).

    Raises ValueError when ``axis_rows`` mirrors space (determinant -1)."""
    # Imported here: scipy.spatial takes most of a second to import, and a replay, which
    # only bounds the poses' distance, should not wait for it.
    import numpy as np
    from scipy.spatial.transform import Rotation

    mapping = np.asarray(axis_rows, dtype=float)
    if np.linalg.det(mapping) < 0:
        raise ValueError("mirrors the space (a left-handed frame)")
    roll, pitch, yaw = rotation_rpy_deg
    turn = Rotation.from_euler("ZYX", [yaw, pitch, roll], degrees=True)
    total = turn * Rotation.from_matrix(mapping)
    matrix = total.as_matrix()
    return (tuple(tuple(float(v) for v in row) for row in matrix),  # type: ignore[return-value]
            tuple(float(v) for v in total.as_quat()))  # type: ignore[return-value]
