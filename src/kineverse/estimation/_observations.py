"""Observed poses of parts: validation and conversion to stacks of 4×4 transforms."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import EstimationError

__all__ = ["MIN_OBSERVATIONS", "as_poses", "relative_poses", "validate_observations"]

MIN_OBSERVATIONS = 6
"""Fewer observations per part than this identify no 1-DoF joint (the screw has 11
parameters besides the joint values; each observation gives 6 numbers and costs 1)."""

_ORTHONORMAL_TOL = 1e-3
_QUATERNION_TOL = 1e-3


def as_poses(value: Any, part: str) -> np.ndarray:
    """A part's observations as an (n, 4, 4) array of rigid transforms.

    Args:
        value: (n, 4, 4) homogeneous transforms, or (n, 7) rows ``x y z qx qy qz qw``
            (quaternions of unit norm within 1e-3; they are normalised).
        part: the part's name, for error messages.

    Raises:
        EstimationError: wrong shape, NaN or infinite entries, a rotation that is not
            orthonormal with determinant +1, a bottom row that is not (0, 0, 0, 1).
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        msg = f"part {part!r}: observations are not numbers ({exc})"
        raise EstimationError(msg, part=part) from exc
    if a.ndim == 2 and a.shape[1] == 7:
        a = _from_quaternions(a, part)
    if a.ndim != 3 or a.shape[1:] != (4, 4):
        raise EstimationError(
            f"part {part!r}: observations must be (n, 4, 4) transforms or (n, 7) rows "
            f"x y z qx qy qz qw, got shape {a.shape}",
            part=part,
        )
    bad = ~np.isfinite(a).all(axis=(1, 2))
    if bad.any():
        raise EstimationError(
            f"part {part!r}: observation {int(np.argmax(bad))} has NaN or infinite entries "
            "(drop missing observations of every part at that time instead)",
            part=part,
        )
    if not np.allclose(a[:, 3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise EstimationError(f"part {part!r}: a bottom row is not (0, 0, 0, 1)", part=part)
    r = a[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(r)
    bad = (err > _ORTHONORMAL_TOL) | (det < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise EstimationError(
            f"part {part!r}: the rotation of observation {i} is not orthonormal with "
            f"determinant +1 (|RᵀR − I| = {err[i]:.2g}, det = {det[i]:.3g})",
            part=part,
        )
    return a


def _from_quaternions(a: np.ndarray, part: str) -> np.ndarray:
    if not np.isfinite(a).all():
        i = int(np.argmax(~np.isfinite(a).all(axis=1)))
        raise EstimationError(
            f"part {part!r}: observation {i} has NaN or infinite entries", part=part
        )
    norm = np.linalg.norm(a[:, 3:], axis=1)
    bad = np.abs(norm - 1.0) > _QUATERNION_TOL
    if bad.any():
        i = int(np.argmax(bad))
        raise EstimationError(
            f"part {part!r}: quaternion {i} has norm {norm[i]:.4g}, not 1", part=part
        )
    x, y, z, w = (a[:, 3 + k] / norm for k in range(4))
    out = np.zeros((len(a), 4, 4))
    out[:, 0] = np.c_[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), a[:, 0]]
    out[:, 1] = np.c_[2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), a[:, 1]]
    out[:, 2] = np.c_[2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), a[:, 2]]
    out[:, 3, 3] = 1.0
    return out


def validate_observations(
    observations: Mapping[str, Any], timestamps: Any = None
) -> dict[str, np.ndarray]:
    """Every part's observations as (n, 4, 4) arrays of one common length n.

    Args:
        observations: part name → poses (see :func:`as_poses`); at least two parts.
        timestamps: optional (n,) times of the observations, strictly increasing, or a
            mapping part → its times (then every part's must agree to 1 µs).

    Raises:
        EstimationError: fewer than two parts or than :data:`MIN_OBSERVATIONS`
            observations, unequal lengths, timestamps not strictly increasing or
            (per part) not the same for every part, or any pose :func:`as_poses` rejects.
    """
    if not isinstance(observations, Mapping) or len(observations) < 2:
        raise EstimationError("observations must map at least two part names to their poses")
    poses = {str(name): as_poses(value, str(name)) for name, value in observations.items()}
    lengths = {name: len(p) for name, p in poses.items()}
    n = min(lengths.values())
    if len(set(lengths.values())) > 1:
        raise EstimationError(
            "every part needs one observation per time step; lengths differ: "
            + ", ".join(f"{k}={v}" for k, v in lengths.items())
        )
    if n < MIN_OBSERVATIONS:
        raise EstimationError(
            f"{n} observations per part are too few: at least {MIN_OBSERVATIONS} are needed"
        )
    if isinstance(timestamps, Mapping):
        _same_times(timestamps, poses)
        timestamps = next(iter(timestamps.values()))
    if timestamps is not None:
        t = _times(timestamps, n)
        if t is None:
            raise EstimationError(
                f"timestamps must be {n} finite, strictly increasing times (one per observation)"
            )
    return poses


def _times(value: Any, n: int) -> np.ndarray | None:
    try:
        t = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    if len(t) != n or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        return None
    return t


def _same_times(stamps: Mapping[str, Any], poses: Mapping[str, np.ndarray]) -> None:
    """Per-part timestamps must cover the same parts and agree (to 1 µs)."""
    if set(map(str, stamps)) != set(poses):
        raise EstimationError(
            "per-part timestamps must name exactly the observed parts: "
            f"got {sorted(map(str, stamps))}, observed {sorted(poses)}"
        )
    first_name = next(iter(stamps))
    first = _times(stamps[first_name], len(poses[str(first_name)]))
    for name, value in stamps.items():
        t = _times(value, len(poses[str(name)]))
        if t is None:
            raise EstimationError(
                f"part {name!r}: timestamps must be one finite, strictly increasing time per "
                "observation",
                part=str(name),
            )
        if first is not None and len(t) == len(first) and np.abs(t - first).max() > 1e-6:
            k = int(np.argmax(np.abs(t - first) > 1e-6))
            raise EstimationError(
                f"part {name!r} was observed at other times than {first_name!r} (step {k}: "
                f"{t[k]:.6f} vs {first[k]:.6f} s): resample the parts onto common time steps",
                part=str(name),
            )


def relative_poses(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """T_parent_child = T_parent⁻¹ · T_child for stacks of (n, 4, 4) rigid transforms."""
    inv = np.zeros_like(parent)
    rt = np.transpose(parent[:, :3, :3], (0, 2, 1))
    inv[:, :3, :3] = rt
    inv[:, :3, 3] = -np.einsum("nij,nj->ni", rt, parent[:, :3, 3])
    inv[:, 3, 3] = 1.0
    return inv @ child
