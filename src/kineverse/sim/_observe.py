"""Pose observations as the original simulator's plugin made them: every link whose frame
origin lies in the camera's view cone, with distance-dependent noise σ = 2^(α·d) − 1
(thesis eq. 4.25), applied in the link's own frame."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .. import math as km

__all__ = ["PoseObserver", "noise_sigma"]


def noise_sigma(alpha: float, distance: np.ndarray | float) -> np.ndarray:
    """σ = 2^(α·d) − 1 (thesis eq. 4.25; Table 4.3: α = 0.01 gives 0.0069 at 1 m)."""
    return np.exp2(alpha * np.asarray(distance, dtype=float)) - 1.0


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


@dataclass
class PoseObserver:
    """A camera's view cone (``fov`` horizontal field of view [rad] about the camera
    frame's x axis, ``near``–``far`` [m]) and the noise factor ``alpha``.

    Unlike the original (quarter-sphere directions, an unnormalised quaternion about
    (1, 1, 1)), directions and rotation axes are uniform on the sphere: the translation
    has a N(0, σ) length, the rotation a N(0, σ) angle.
    """

    fov: float = np.radians(54.0)
    near: float = 0.4
    far: float = 6.0
    alpha: float = 0.01
    seed: int | None = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def visible(
        self, T_world_camera: np.ndarray, points: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mask and distances of ``points`` (N, 3) inside the cone: near < d < far and
        c2o·x_cam > cos(fov/2)·d, as the original plugin tested."""
        c2o = np.asarray(points, dtype=float) - T_world_camera[:3, 3]
        d = np.linalg.norm(c2o, axis=1)
        ahead = c2o @ T_world_camera[:3, 0]
        inside = (d > self.near) & (d < self.far) & (ahead > np.cos(self.fov / 2) * d)
        return inside, d

    def observe(
        self, T_world_camera: np.ndarray, poses: Mapping[str, np.ndarray]
    ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """The noisy poses of the visible frames and the σ each got."""
        names = list(poses)
        if not names:
            return {}, {}
        T = np.stack([poses[n] for n in names])
        inside, d = self.visible(T_world_camera, T[:, :3, 3])
        idx = np.flatnonzero(inside)
        sigma = noise_sigma(self.alpha, d[idx])
        out: dict[str, np.ndarray] = {}
        shifts = _unit(self.rng, len(idx)) * self.rng.normal(0.0, 1.0, len(idx))[:, None]
        axes = _unit(self.rng, len(idx))
        angles = self.rng.normal(0.0, 1.0, len(idx)) * sigma
        for k, i in enumerate(idx):
            noise = np.eye(4)
            if sigma[k] > 0:
                noise = km.axis_angle(axes[k], float(angles[k]))
                noise[:3, 3] = shifts[k] * sigma[k]
            out[names[i]] = T[i] @ noise
        return out, {names[i]: float(s) for i, s in zip(idx, sigma, strict=True)}
