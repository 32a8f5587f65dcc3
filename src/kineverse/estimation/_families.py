"""Fitting one joint family to the relative poses of a pair of parts.

Every family is T(q) = M(q) · F with F the pose at q = 0: fixed (M = I), prismatic,
revolute, screw and planar (see :mod:`._consensus`). Fitting is sample consensus on
minimal samples (MSAC: truncated cost), then robust least squares over the family's
parameters and every joint value with the families' symbolic Jacobians (:mod:`._refine`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._ball import fit_spherical, rebase, spherical_poses
from ._consensus import TRUNCATION, consensus, errors, values
from ._consensus import predict as _predict
from ._noise import Noise, score
from ._pairs import moving
from ._path import KNOTS, fit_path, path_poses
from ._refine import refine

__all__ = [
    "DOFS",
    "FAMILIES",
    "PARAMS",
    "PRIOR",
    "TRUNCATION",
    "FamilyFit",
    "Noise",
    "errors",
    "excess",
    "fit_family",
    "simplest",
]

FAMILIES = ("fixed", "prismatic", "revolute", "screw", "planar", "spherical", "path")
"""The joint families :func:`fit_family` knows."""

# parameters for the BIC: the rest pose F (6) and the family's own (axis 2, origin line 2,
# pitch 1, plane normal 2, centre 3); each observation that moves also pays for its joint values
PARAMS = {"fixed": 6, "prismatic": 8, "revolute": 10, "screw": 11, "planar": 8, "spherical": 9,
          "path": 6 * KNOTS}  # fmt: skip
DOFS = {"fixed": 0, "prismatic": 1, "revolute": 1, "screw": 1, "planar": 3, "spherical": 3,
        "path": 1}  # fmt: skip
# −2 log of the prior odds of the families that contain a simpler one (the screw the
# revolute joint at pitch 0, the planar one both 1-DoF joints, the spherical one the
# revolute joints through its centre, the path every 1-DoF family): 1 : 100. BIC alone
# picks a family with one unneeded parameter whenever it gains χ²₁ > log n: 8 % of the
# time at n = 20, 1.4 % at n = 500 — once in a kitchen of 23 joints. At these odds the
# extra parameter must gain 9.2 + log n (p < 0.1 %)
PRIOR = {"fixed": 0.0, "prismatic": 0.0, "revolute": 0.0, "screw": 9.21, "planar": 9.21,
         "spherical": 9.21, "path": 9.21}  # fmt: skip
_SAMPLES = 30
_SIGNIFICANT = 3.0  # σ an extending family's extra parameter must differ from the nested value
_EXPLAINS_MORE = 0.2  # share of the observations
_UNDETERMINED_DEG = 10.0  # an axis of this 1σ does not identify a joint (as in _estimate)


@dataclass(frozen=True, eq=False)
class FamilyFit:
    """One family fitted to the relative poses T_parent_child of a pair.

    ``axis`` (unit, parent frame; the plane's normal for planar; None for fixed),
    ``origin`` (a point on the axis, parent frame; revolute and screw only, the point
    nearest the parent's origin; spherical: the centre), ``pitch`` [m/rad] (screw),
    ``offset`` (T at q = 0),
    ``values`` (q per observation, 0 at the rest: the pose that explains most of them;
    m or rad; for planar (n, 3) rows x, y, θ along the plane axes that
    :meth:`~kineverse.kinematics.PlanarJoint.plane_axes` gives for the normal; for
    spherical (n, 3) rotation vectors about the centre, see :mod:`._ball`),
    ``residuals`` ((n, 2): position [m], rotation [rad] error per observation),
    ``inliers``, ``costs`` (each observation's share of ``cost``), ``cost`` (−2
    log-likelihood up to a constant, outliers truncated at χ²₆(0.999); for a moving
    family each observation that the rest pose q = 0 does not explain pays log n for
    each of its joint values), ``bic`` (cost + the family's parameter count · log n +
    −2 log of its prior odds, :data:`PRIOR`) and ``std`` (1σ of ``axis_deg``,
    ``origin_m``, ``pitch``: the Gauss–Newton covariance on the inliers scaled by their
    residual variance).

    The ``path`` family has ``controls`` (the B-spline's, in ``offset``'s frame, see
    :mod:`kineverse.estimation._path`) and ``values`` s ∈ [0, 1] along the path; its
    ``offset`` is the pair's rest pose (the spline's frame), ``inverse`` marks the fit
    seen from the child.
    """

    family: str
    offset: np.ndarray
    values: np.ndarray
    residuals: np.ndarray
    inliers: np.ndarray
    cost: float
    bic: float
    axis: np.ndarray | None = None
    origin: np.ndarray | None = None
    pitch: float = 0.0
    std: dict[str, float] = field(default_factory=dict)
    costs: np.ndarray | None = None
    controls: np.ndarray | None = None
    inverse: bool = False

    def poses(self, values: np.ndarray | None = None) -> np.ndarray:
        """(n, 4, 4) relative poses the fit predicts at ``values`` (default: its own)."""
        q = self.values if values is None else np.asarray(values, dtype=float)
        if self.family == "path":
            assert self.controls is not None
            out = path_poses(self.offset, self.controls, q)
            return np.linalg.inv(out) if self.inverse else out
        return predict(self.family, self.axis, self.origin, self.pitch, self.offset, q)


def predict(family, axis, origin, pitch, offset, q) -> np.ndarray:
    """(n, 4, 4): the poses ``family`` predicts at joint values ``q`` (see
    :func:`._consensus.predict`; spherical: :func:`._ball.spherical_poses`)."""
    if family == "spherical":
        return spherical_poses(origin, offset, q)
    return _predict(family, axis, origin, pitch, offset, q)


def simplest(best: FamilyFit, fits: dict[str, FamilyFit]) -> FamilyFit:
    """The selected fit among ``fits`` given ``best`` (the lowest BIC):

    * a fit that leaves :data:`_EXPLAINS_MORE` more of the observations unexplained than
      another family does is not the better explanation: the family of the lowest BIC
      among those explaining the most is taken (the BIC charges every joint value of every
      moving observation log n, so a 3-DoF family explaining everything can lose to a
      1-DoF one that calls a third of it outliers);
    * a rotation about an undetermined axis (1σ beyond 10°: a short arc of a large radius)
      is the translation it approximates where the prismatic fit explains as much;
    * a screw whose pitch is within 3σ of zero is its revolute (the BIC takes one more
      parameter when it lowers the cost by log n, about 2σ: on a revolute joint the screw
      would win one fit in 30–100 by chance)."""
    most = max(float(f.inliers.mean()) for f in fits.values())
    if best.inliers.mean() < most - _EXPLAINS_MORE:
        best = min(
            (f for f in fits.values() if f.inliers.mean() >= most - _EXPLAINS_MORE),
            key=lambda f: f.bic,
        )
    prismatic = fits.get("prismatic")
    if (
        best.family in ("revolute", "screw")
        and prismatic is not None
        and not best.std.get("axis_deg", np.inf) < _UNDETERMINED_DEG
        and prismatic.inliers.mean() >= best.inliers.mean() - 0.05
    ):
        return prismatic
    revolute = fits.get("revolute")
    if best.family == "screw" and revolute is not None:
        if abs(best.pitch) < _SIGNIFICANT * best.std.get("pitch", np.inf):
            return revolute
    return best


def excess(fit: FamilyFit, rel: np.ndarray, noise: Noise) -> float:
    """How much more the inliers of ``fit`` cost than the noise explains: their χ² minus
    (6 − d) each, what a family that fits them exactly leaves. A structured residual (a
    revolute fitted to a crank-slider's piston seen from the crank) that a richer family
    may explain; on a right fit it is 0 ± √(2 (6 − d) n). ``rel``: the fit's
    observations."""
    s = score(fit.poses(), rel, noise)[fit.inliers]
    return max(0.0, float(s.sum() - (6 - DOFS[fit.family]) * len(s)))


def _still_scores(poses: np.ndarray, obs: np.ndarray, noise: Noise) -> np.ndarray:
    """(m, n): :func:`score` of every observation against each of the m fixed ``poses``
    (one call for all of them)."""
    m, n = len(poses), len(obs)
    pred = np.repeat(poses, n, axis=0)
    return score(pred, np.tile(obs, (m, 1, 1)), noise).reshape(m, n)


def _fit_fixed(obs: np.ndarray, noise: Noise, rng: np.random.Generator) -> tuple:
    picks = rng.choice(len(obs), size=min(_SAMPLES, len(obs)), replace=False)
    costs = np.minimum(_still_scores(obs[picks], obs, noise), TRUNCATION).sum(axis=1)
    best = obs[picks[int(np.argmin(costs))]]
    inl = score(np.repeat(best[None], len(obs), 0), obs, noise) < TRUNCATION
    u, _, vt = np.linalg.svd(obs[inl, :3, :3].sum(axis=0))
    offset = np.eye(4)
    offset[:3, :3] = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
    offset[:3, 3] = obs[inl, :3, 3].mean(axis=0)
    return offset, {}


def _fit_moving(
    family: str, obs: np.ndarray, noise: Noise, rng: np.random.Generator, rest: np.ndarray
):
    """Sample consensus (guided to the observations away from ``rest``), then robust
    least squares over the parameters and the inliers' joint values, repeated while the
    refined fit changes which observations are inliers (at most thrice); outliers' joint
    values are their closed-form best for the final parameters.

    A minimal sample's candidate is too rough for a pair's full covariance, whose error
    along a long lever arm is small (2σ_p² against σ_r² |p|² across it): the consensus
    and the first inliers use the pair's isotropic bound, the refined fits the full
    covariance."""
    loose = Noise(position=noise.position, rotation=noise.rotation)
    moves = np.flatnonzero(moving(obs, rest, noise))
    start = consensus(family, obs, loose, rng, moves, rest)
    if start is None:
        return None
    axis, origin, pitch, offset, q = start
    inliers = score(predict(family, *start), obs, loose) < TRUNCATION
    for _ in range(3):
        if inliers.sum() < 3:
            return None
        fit = refine(family, obs[inliers], noise, axis, origin, pitch, offset, q[inliers])
        axis, origin, pitch, offset = fit.axis, fit.origin, fit.pitch, fit.offset
        q = values(family, axis, origin, pitch, offset, obs, noise)
        q[inliers] = fit.q
        now = score(predict(family, axis, origin, pitch, offset, q), obs, noise)
        if ((now < TRUNCATION) == inliers).all():
            break
        inliers = now < TRUNCATION
    return axis, origin, pitch, offset, q, fit.std(family)


def _rest_candidates(q: np.ndarray) -> np.ndarray:
    """Joint values that may be the rest: 17 quantiles of the inliers' (rows for planar)."""
    if len(q) == 0:
        return np.zeros((1, *q.shape[1:]))
    order = np.argsort(q if q.ndim == 1 else np.linalg.norm(q - np.median(q, axis=0), axis=1))
    return q[order[np.linspace(0, len(q) - 1, 17).astype(int)]]


def fit_family(
    family: str,
    obs: np.ndarray,
    noise: Noise,
    seed: int = 0,
    *,
    rest: np.ndarray | None = None,
) -> FamilyFit | None:
    """Fit ``family`` to the (n, 4, 4) relative poses ``obs`` (a time series); None if
    no minimal sample shows enough motion for it (e.g. a revolute joint on observations
    that do not turn). ``rest``: the pair's rest pose (the fixed fit's offset) if known;
    the consensus samples the observations that move away from it."""
    rng = np.random.default_rng(seed)
    axis = origin = controls = None
    pitch, std = 0.0, {}
    if family == "fixed":
        offset, std = _fit_fixed(obs, noise, rng)
        q = np.zeros(len(obs))
    else:
        if rest is None:
            rest = _fit_fixed(obs, noise, np.random.default_rng(seed))[0]
        if family == "path":
            path = fit_path(obs, noise, rest, rng)
            if path is None:
                return None
            offset, controls, q, std = rest, path.controls, path.q, path.std
        elif family == "spherical":
            found = fit_spherical(obs, noise, rest, rng, np.flatnonzero(moving(obs, rest, noise)))
            if found is None:
                return None
            origin, offset, q, std = found
        else:
            found = _fit_moving(family, obs, noise, rng, rest)
            if found is None:
                return None
            axis, origin, pitch, offset, q, std = found

    def model(q: np.ndarray) -> np.ndarray:
        if family == "path":
            assert controls is not None
            return path_poses(offset, controls, q)
        return predict(family, axis, origin, pitch, offset, q)

    pred = model(q)
    err, sq = errors(pred, obs), score(pred, obs, noise)
    rho = np.minimum(sq, TRUNCATION)
    log_n = float(np.log(len(obs)))
    if family != "fixed":
        # an observation's own joint values cost log n each, paid only where the rest pose
        # does not explain it: noise alone does not buy a moving joint. The rest is the
        # joint value (among the inliers' quantiles) that explains the most; it becomes
        # q = 0: F ← M(q_rest) F (the path keeps s, which is absolute)
        price = DOFS[family] * log_n
        q_rests = _rest_candidates(q[sq < TRUNCATION])
        poses = model(q_rests)
        totals = np.minimum(np.minimum(_still_scores(poses, obs, noise), TRUNCATION), rho + price)
        k_best = int(np.argmin(totals.sum(axis=1)))
        rho = totals[k_best]
        if family == "spherical":  # rotation vectors do not subtract
            offset, q = poses[k_best], rebase(q, q_rests[k_best])
        elif family != "path":
            offset, q = poses[k_best], q - q_rests[k_best]
    cost = float(rho.sum())
    k = PARAMS[family]
    return FamilyFit(
        family=family,
        offset=offset,
        values=q,
        residuals=err,
        inliers=sq < TRUNCATION,
        cost=cost,
        bic=cost + k * log_n + PRIOR[family],
        axis=axis,
        origin=origin,
        pitch=float(pitch),
        std=std,
        costs=rho,
        controls=controls,
    )
