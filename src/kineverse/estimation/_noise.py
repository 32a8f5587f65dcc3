"""The noise model of observed poses and of the relative poses of two parts.

:class:`Noise` is per axis: an observed pose is the true one moved by a translation with
independent N(0, σ_p²) components and rotated by a rotation vector with independent
N(0, σ_r²) components (covariance σ² I, each in the part's own frame). A pose error then
has RMS length √3 σ; :meth:`Noise.from_rms` converts from that convention (the tracker's:
a displacement of RMS length σ in a random direction).

The relative pose T = T_a⁻¹ T_b of two such parts has the residual (dp, dr) (position in
a's frame, rotation vector in b's: R_obs = R Exp(dr)) with covariance
Σ = [[2σ_p² I + σ_r² [p]×[p]×ᵀ, −σ_r² [p]× R], [·ᵀ, 2σ_r² I]] (p, R: T's translation and
rotation): a's rotation error moves b by the lever arm p and shows in dr as well.
:func:`score` is the squared Mahalanobis length under Σ (in closed form), :func:`whitening`
the matching W = chol(Σ)⁻¹ for least squares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Noise", "PairNoise", "pair_noise", "score", "whitening"]


@dataclass(frozen=True)
class Noise:
    """Standard deviations of an observed pose's noise per axis: ``position`` [m] along
    each of x, y, z and ``rotation`` [rad] about each axis (a pose's error then has
    RMS length √3 σ; see :meth:`from_rms`). For :func:`estimate_articulation` the noise
    of each part's pose in its own frame; for :func:`fit_family` that of the relative
    poses."""

    position: float = 0.005
    rotation: float = float(np.radians(2.0))

    @classmethod
    def from_rms(cls, position: float, rotation: float) -> Noise:
        """The noise whose position and rotation errors have RMS lengths ``position``
        [m] and ``rotation`` [rad] (isotropic: σ per axis = RMS / √3). The tracker's
        noise model (a displacement of N(0, σ) length in a random direction, a rotation
        of N(0, σ) angle about a random axis) is this one with RMS = σ."""
        return cls(position=position / np.sqrt(3), rotation=rotation / np.sqrt(3))


@dataclass(frozen=True)
class PairNoise(Noise):
    """A pair's noise: the scalar bound :func:`pair_noise` gives (for thresholds on
    motion) with the parts' own noise ``each``, from which :func:`score` and
    :func:`whitening` use every observation's full covariance."""

    each: Noise | None = None


def pair_noise(noise: Noise, rel: np.ndarray) -> PairNoise:
    """The noise of relative poses T_a⁻¹ T_b when each part's pose has ``noise`` (in its
    own frame): both parts' errors add, and the parent's rotation error moves the child's
    position by the lever arm between them (per axis, averaged over the directions)."""
    lever2 = float(np.mean(np.sum(rel[:, :3, 3] ** 2, axis=1)))
    position = np.sqrt(2 * noise.position**2 + 2 / 3 * noise.rotation**2 * lever2)
    rotation = float(np.sqrt(2) * noise.rotation)
    return PairNoise(position=float(position), rotation=rotation, each=noise)


_I, _J = [2, 0, 1], [1, 2, 0]  # vee(A) = (A[2,1] − A[1,2], A[0,2] − A[2,0], A[1,0] − A[0,1]) / 2


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, _J] * b[:, _I] - a[:, _I] * b[:, _J]


def score(pred: np.ndarray, obs: np.ndarray, noise: Any) -> np.ndarray:
    """(n,): each observed pose's squared normalised error from the predicted ``pred``
    (χ²₆-distributed for inliers). With a :class:`PairNoise`, under the relative pose's
    full covariance: conditioned on the rotation error dr, the position error
    e = dp + ½ p × (R dr) has variance 2σ_p² along the lever arm p and
    2σ_p² + σ_r² |p|² / 2 across it; dr has 2σ_r² per axis.

    dr is vee(R_predᵀ R_obs) = sin θ · axis, θ to within 2 % up to 20°; beyond 90° (where
    sin θ falls again) it is scaled to length π, an outlier under any noise model here."""
    dp = obs[:, :3, 3] - pred[:, :3, 3]
    rel = np.swapaxes(pred[:, :3, :3], 1, 2) @ obs[:, :3, :3]
    dr = 0.5 * (rel[:, _I, _J] - rel[:, _J, _I])
    dr2 = np.einsum("ni,ni->n", dr, dr)
    turned = rel[:, 0, 0] + rel[:, 1, 1] + rel[:, 2, 2] < 1.0  # cos θ < 0
    if turned.any():
        dr[turned] *= (np.pi / np.sqrt(np.maximum(dr2[turned], 1e-300)))[:, None]
        dr2[turned] = np.pi**2
    each = getattr(noise, "each", None)
    if each is None:
        return np.einsum("ni,ni->n", dp, dp) / noise.position**2 + dr2 / noise.rotation**2
    p = obs[:, :3, 3]
    sp2, sr2 = each.position**2, each.rotation**2
    e = dp + 0.5 * _cross(p, (obs[:, :3, :3] @ dr[:, :, None])[:, :, 0])
    p2 = np.einsum("ni,ni->n", p, p)
    along2 = np.einsum("ni,ni->n", e, p) ** 2 / np.maximum(p2, 1e-300)
    across2 = np.einsum("ni,ni->n", e, e) - along2
    return along2 / (2 * sp2) + across2 / (2 * sp2 + 0.5 * sr2 * p2) + dr2 / (2 * sr2)


def whitening(obs: np.ndarray, noise: Any) -> Any:
    """A function (r, J) → (W r, W J) normalising residuals by their noise: with
    ``noise.each`` (a :class:`PairNoise`) W = chol(Σ)⁻¹ of each observation's covariance
    (module docstring), else W = diag(1/σ_p, 1/σ_r) of the given noise."""
    each = getattr(noise, "each", None)
    if each is None:
        p, r = 1.0 / noise.position, 1.0 / noise.rotation
        scale = np.array([p, p, p, r, r, r])
        return lambda res, jac: (res * scale, jac * scale[:, None])
    n = len(obs)
    t, rot = obs[:, :3, 3], obs[:, :3, :3]
    skew = np.zeros((n, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -t[:, 2], t[:, 1], -t[:, 0]
    skew -= skew.transpose(0, 2, 1)
    sp2, sr2 = each.position**2, each.rotation**2
    cov = np.zeros((n, 6, 6))
    cov[:, :3, :3] = 2 * sp2 * np.eye(3) + sr2 * skew @ skew.transpose(0, 2, 1)
    cov[:, :3, 3:] = -sr2 * skew @ rot
    cov[:, 3:, :3] = cov[:, :3, 3:].transpose(0, 2, 1)
    cov[:, 3:, 3:] = 2 * sr2 * np.eye(3)
    w = np.linalg.inv(np.linalg.cholesky(cov))
    return lambda res, jac: ((w @ res[:, :, None])[:, :, 0], w @ jac)
