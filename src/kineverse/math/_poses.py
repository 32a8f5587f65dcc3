"""Numeric pose conversions between 4×4 homogeneous transforms and ``x y z qx qy qz qw``
rows (the wire form of frames: network, recordings, ROS 2, the simulator)."""

from __future__ import annotations

import numpy as np

__all__ = ["matrices_from_poses", "poses_from_matrices"]


def poses_from_matrices(T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) homogeneous transforms → (N, 7) rows ``x y z qx qy qz qw`` (qw ≥ 0)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    R = T[:, :3, :3]
    q = np.empty((len(T), 4))
    d = np.stack([R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2], R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    branch = np.argmax(d, axis=1)  # Shepperd: the largest diagonal term keeps √ away from 0
    for k in range(4):
        i = branch == k
        if not i.any():
            continue
        r = R[i]
        if k == 0:
            s = 2 * np.sqrt(1 + d[i, 0])
            q[i] = (
                np.stack(
                    [
                        r[:, 2, 1] - r[:, 1, 2],
                        r[:, 0, 2] - r[:, 2, 0],
                        r[:, 1, 0] - r[:, 0, 1],
                        s * s / 4,
                    ],
                    1,
                )
                / s[:, None]
            )
            continue
        a, b, c = k - 1, k % 3, (k + 1) % 3
        s = 2 * np.sqrt(np.maximum(1 + r[:, a, a] - r[:, b, b] - r[:, c, c], 1e-300))
        part = np.empty((len(r), 4))
        part[:, a] = s * s / 4
        part[:, b] = r[:, a, b] + r[:, b, a]
        part[:, c] = r[:, a, c] + r[:, c, a]
        part[:, 3] = r[:, c, b] - r[:, b, c]
        q[i] = part / s[:, None]
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return np.concatenate([T[:, :3, 3], q], axis=1)


def matrices_from_poses(P: np.ndarray) -> np.ndarray:
    """(N, 7) rows ``x y z qx qy qz qw`` → (N, 4, 4) homogeneous transforms."""
    P = np.asarray(P, dtype=float).reshape(-1, 7)
    x, y, z, w = (P[:, 3 + i] for i in range(4))
    T = np.zeros((len(P), 4, 4))
    T[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    T[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    T[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    T[:, :3, 3] = P[:, :3]
    T[:, 3, 3] = 1.0
    return T
