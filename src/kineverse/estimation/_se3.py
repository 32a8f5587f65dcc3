"""Vectorised rigid-motion helpers for the estimators (numpy, stacks of n transforms)."""

from __future__ import annotations

import numpy as np

__all__ = [
    "angles", "basis", "reference", "rodrigues", "rotation_vectors", "screw_poses", "vee"
]  # fmt: skip


def rodrigues(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by angles ``q`` about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def rotvec_matrix(v: np.ndarray) -> np.ndarray:
    """The 3×3 rotation of rotation vector ``v``."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    return rodrigues(v / angle, np.array([angle]))[0]


def vee(r: np.ndarray) -> np.ndarray:
    """(n, 3): the axial vector of the skew part of (n, 3, 3) ``r`` (sin θ · axis)."""
    return 0.5 * np.stack(
        [r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1
    )


def rotation_vectors(r: np.ndarray) -> np.ndarray:
    """(n, 3) rotation vectors of (n, 3, 3) rotations (the logarithm; angles below π)."""
    cos = np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    theta = np.arccos(cos)
    scale = np.where(theta < 1e-6, 1.0, theta / np.maximum(np.sin(theta), 1e-9))
    return vee(r) * scale[:, None]


def angles(r: np.ndarray) -> np.ndarray:
    """(n,): the rotation angle of each of (n, 3, 3) rotations."""
    return np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0))


def reference(axis: np.ndarray) -> np.ndarray:
    """The coordinate axis :func:`basis` projects into the plane normal to ``axis``."""
    return np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])


def basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``axis`` to a right-handed orthonormal basis (the
    plane axes of :class:`~kineverse.kinematics.PlanarJoint` for that normal)."""
    e = reference(axis)
    u = e - (e @ axis) * axis
    u /= np.linalg.norm(u)
    return u, _cross(axis, u)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def screw_poses(
    axis: np.ndarray, point: np.ndarray, pitch: float, offset: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """(n, 4, 4): rotation by q about the line (``axis`` through ``point``) with
    translation ``pitch · q`` along it, applied to ``offset`` (the pose at q = 0)."""
    rot = rodrigues(axis, q)
    out = np.zeros((len(q), 4, 4))
    out[:, :3, :3] = rot @ offset[:3, :3]
    shift = point - rot @ point + pitch * q[:, None] * axis
    out[:, :3, 3] = rot @ offset[:3, 3] + shift
    out[:, 3, 3] = 1.0
    return out


def slide_poses(axis: np.ndarray, offset: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 4, 4): translation by q along ``axis`` applied to ``offset``."""
    out = np.repeat(offset[None], len(q), axis=0)
    out[:, :3, 3] += q[:, None] * axis
    return out
