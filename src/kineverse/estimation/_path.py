"""The generic 1-DoF path family: a smooth curve in SE(3) over one parameter s ∈ [0, 1],
for motions no parametric family explains (a four-bar's coupler, a cam).

T(s) = F · (exp[w(s)], t(s)), with (t, w)(s) = Σ_k B_k(s) c_k a clamped cubic B-spline of
:data:`KNOTS` control points c_k ∈ R⁶ (translation and rotation vector in F's frame) —
6 · KNOTS parameters in the BIC. The residual of a pose given the spline's value (t, w)
and its Jacobian are a Kineverse expression compiled once; the chain rule through the
B-spline basis (linear in the controls) is numeric.

Start: the observations are ordered along the curve by their geodesic distance in a
nearest-neighbour graph (outliers stay unconnected), the controls fitted linearly to
their local coordinates; then robust least squares over the controls and every s.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from scipy.interpolate import BSpline
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .. import math as km
from ._consensus import TRUNCATION
from ._noise import whitening
from ._refine import covariance, solve
from ._se3 import rotation_vectors as _log
from ._se3 import rotvec_matrix
from ._symbolic import observation_rows

__all__ = ["KNOTS", "PathFit", "breaks", "fit_path", "path_poses", "power_form"]

KNOTS = 6
"""Control points of the path's cubic B-spline."""
_NEIGHBOURS = 8
_GRAPH_POINTS = 160
_ITERATIONS = 10  # the path has flat directions (its parametrisation): stop early


def _knots() -> np.ndarray:
    inner = np.linspace(0.0, 1.0, KNOTS - 2)
    return np.r_[0.0, 0.0, 0.0, inner, 1.0, 1.0, 1.0]


@cache
def _basis() -> tuple[BSpline, BSpline]:
    spline = BSpline(_knots(), np.eye(KNOTS), 3, extrapolate=False)
    return spline, spline.derivative()


def basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, KNOTS) B-spline basis values and derivatives at ``s`` (clipped to [0, 1])."""
    b, db = _basis()
    s = np.clip(s, 0.0, 1.0)
    return np.nan_to_num(b(s)), np.nan_to_num(db(s))


def local(offset: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """(n, 6): the poses ``obs`` in ``offset``'s frame as (translation, rotation vector)."""
    rel = np.linalg.inv(offset) @ obs
    return np.concatenate([rel[:, :3, 3], _log(rel[:, :3, :3])], axis=1)


def breaks() -> np.ndarray:
    """The spline's interior breakpoints in s."""
    return np.linspace(0.0, 1.0, KNOTS - 2)[1:-1]


def power_form(controls: np.ndarray) -> np.ndarray:
    """(KNOTS, 6): the path's coefficients in the truncated-power form of
    :class:`~kineverse.kinematics.PathJoint` (a₀ … a₃, then one per break); exact, the
    two span the same cubic splines."""
    s = np.linspace(0.0, 1.0, 8 * KNOTS)
    design = np.stack(
        [np.ones_like(s), s, s**2, s**3, *(np.maximum(s - b, 0.0) ** 3 for b in breaks())], axis=1
    )
    return np.linalg.lstsq(design, basis(s)[0] @ controls, rcond=None)[0]


def path_poses(offset: np.ndarray, controls: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(n, 4, 4): the path's poses at parameters ``s``."""
    c = basis(np.asarray(s, dtype=float).reshape(-1))[0] @ controls
    out = np.repeat(np.eye(4)[None], len(c), axis=0)
    for i, row in enumerate(c):
        out[i, :3, :3] = rotvec_matrix(row[3:])
        out[i, :3, 3] = row[:3]
    return offset @ out


@cache
def _residual() -> km.CompiledFunction:
    """r (6) and ∂r/∂(t, w) (6 × 6) of one observation; inputs (t, w), the observation
    (12) and F (rotation 9, translation 3)."""
    c = [km.Position(f"estimation/path/c{i}") for i in range(6)]
    o = [km.Position(f"estimation/o{i}") for i in range(12)]
    f = [km.Position(f"estimation/f{i}") for i in range(12)]
    rot_f = km.matrix([f[0:3], f[3:6], f[6:9]])
    rot = rot_f @ km.rotation_vector(c[3], c[4], c[5])[0:3, 0:3]
    t = km.vector(f[9:12]) + rot_f @ km.vector(c[0:3])
    e = rot.T @ km.matrix([o[0:3], o[3:6], o[6:9]])
    dr = 0.5 * km.vector([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    r = km.vstack([km.vector(o[9:12]) - t, dr])
    jac = km.jacobian(r, [x.derivative() for x in c])
    return km.compile({"r": r, "J": jac}, [*c, *o, *f], backend="c", name="kv_path")


class _Problem:
    k, d = 6 * KNOTS, 1

    def __init__(self, obs: np.ndarray, offset: np.ndarray, noise) -> None:
        self.n = len(obs)
        self.x = np.zeros((self.n, 30))
        self.x[:, 6:18] = observation_rows(obs)
        self.x[:, 18:30] = np.r_[offset[:3, :3].reshape(-1), offset[:3, 3]]
        self.whiten = whitening(obs, noise)

    def evaluate(self, controls: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b, db = basis(q[:, 0])
        self.x[:, :6] = b @ controls
        out = _residual().batch(self.x)
        r, jc = self.whiten(out["r"], out["J"])
        jx = (jc[:, :, None, :] * b[:, None, :, None]).reshape(self.n, 6, self.k)
        jq = jc @ (db @ controls)[:, :, None]
        return r, np.concatenate([jx, jq], axis=2)

    def step(self, controls: np.ndarray, dx: np.ndarray) -> np.ndarray:
        return controls + dx.reshape(KNOTS, 6)

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, 0.0, 1.0)


def _order(x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Indices of (up to :data:`_GRAPH_POINTS`) points of the largest connected part of
    their nearest-neighbour graph, and each one's geodesic position along it in [0, 1]."""
    pick = np.sort(rng.choice(len(x), size=min(_GRAPH_POINTS, len(x)), replace=False))
    y = x[pick]
    dist = np.linalg.norm(y[:, None] - y[None], axis=2)
    near = np.argsort(dist, axis=1)[:, 1 : _NEIGHBOURS + 1]
    rows = np.repeat(np.arange(len(y)), near.shape[1])
    keep = dist[rows, near.reshape(-1)] < 4 * np.sqrt(TRUNCATION)  # no jumps across gaps
    cols = near.reshape(-1)
    graph = csr_matrix((dist[rows, cols][keep], (rows[keep], cols[keep])), shape=dist.shape)
    graph = graph.maximum(graph.T)
    _, label = connected_components(graph, directed=False)
    main = label == np.bincount(label).argmax()
    idx = np.flatnonzero(main)
    start = idx[0]
    for _ in range(2):  # double sweep: from the farthest point of the farthest point
        g = dijkstra(graph, indices=start)
        start = idx[np.argmax(g[idx])]
    g = dijkstra(graph, indices=start)[idx]
    return pick[idx], g / max(float(g.max()), 1e-12)


class PathFit:
    """The fitted path: ``controls`` (KNOTS, 6), ``q`` (n,) parameters, squared
    normalised errors ``s`` and the parameter covariance's residual ``scale``."""

    def __init__(self, controls, q, s, scale, std):
        self.controls, self.q, self.s, self.scale, self.std = controls, q, s, scale, std


def fit_path(obs: np.ndarray, noise, rest: np.ndarray, rng: np.random.Generator) -> PathFit | None:
    """Fit the path family to the (n, 4, 4) relative poses ``obs`` around the rest pose
    ``rest`` (the fixed fit); None if too few observations line up along a curve."""
    x = local(rest, obs)
    scaled = x / np.r_[[noise.position] * 3, [noise.rotation] * 3]
    idx, s0 = _order(scaled, rng)
    if len(idx) < 2 * KNOTS or np.ptp(scaled[idx], axis=0).max() < 3:
        return None
    b, _ = basis(s0)
    controls = np.linalg.lstsq(b, x[idx], rcond=None)[0]
    q = values(obs, rest, controls, noise)
    q[idx] = s0
    inliers = np.zeros(len(obs), dtype=bool)
    inliers[idx] = True
    for _ in range(2):
        prob = _Problem(obs[inliers], rest, noise)
        controls, q_in, r, jac, s = solve(prob, controls, q[inliers], _ITERATIONS)
        q = values(obs, rest, controls, noise)
        q[inliers] = q_in[:, 0]
        now = _errors(obs, rest, controls, q, noise) < TRUNCATION
        if (now == inliers).all() or now.sum() < 2 * KNOTS:
            break
        inliers = now
    cov, scale = covariance(r, jac, s, prob.k, 1)
    pos = np.sqrt(np.maximum(np.diag(cov), 0.0)).reshape(KNOTS, 6)
    return PathFit(controls, q, s, scale, {"controls_m": float(pos[:, :3].max())})


def _errors(obs, rest, controls, q, noise) -> np.ndarray:
    prob = _Problem(obs, rest, noise)
    r, _ = prob.evaluate(controls, q[:, None])
    return np.einsum("ni,ni->n", r, r)


def values(obs: np.ndarray, rest: np.ndarray, controls: np.ndarray, noise) -> np.ndarray:
    """Each observation's best s on a grid of 101 (local coordinates, noise-scaled)."""
    grid = np.linspace(0.0, 1.0, 101)
    curve = basis(grid)[0] @ controls
    w = np.r_[[1 / noise.position] * 3, [1 / noise.rotation] * 3]
    x = local(rest, obs) * w
    d = np.linalg.norm(x[:, None] - (curve * w)[None], axis=2)
    return grid[np.argmin(d, axis=1)]
