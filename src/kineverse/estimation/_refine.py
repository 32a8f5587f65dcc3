"""Least-squares refinement of a 1-DoF family over its parameters and joint values."""

from __future__ import annotations

import numpy as np

from ._se3 import basis, rotvec_matrix, screw_poses, slide_poses, vee

__all__ = ["refine"]

_SCALE = 3.0  # of the Cauchy loss, in units of the noise


def _unpack(family, x, axis0, origin0, offset0):
    e1, e2 = basis(axis0)
    axis = axis0 + x[0] * e1 + x[1] * e2
    axis = axis / np.linalg.norm(axis)
    k = 2
    origin = None
    pitch = 0.0
    if family != "prismatic":
        origin = origin0 + x[2] * e1 + x[3] * e2
        k = 4
        if family == "screw":
            pitch = float(x[4])
            k = 5
    offset = offset0.copy()
    offset[:3, 3] = offset0[:3, 3] + x[k : k + 3]
    offset[:3, :3] = offset0[:3, :3] @ rotvec_matrix(x[k + 3 : k + 6])
    return axis, origin, pitch, offset, k + 6


def _poses(family, axis, origin, pitch, offset, q):
    if family == "prismatic":
        return slide_poses(axis, offset, q)
    return screw_poses(axis, origin, pitch, offset, q)


def refine(family, obs, noise, axis0, origin0, pitch0, offset0, q0, values):
    """Robust least squares from a sample-consensus start over the family's parameters;
    the joint values are projected out (``values`` gives the best q of each observation
    for given parameters). Returns axis, origin, pitch, offset, joint values and the 1σ
    uncertainties (``axis_deg``, ``origin_m``, ``pitch``)."""
    n_global = {"prismatic": 8, "revolute": 10, "screw": 11}[family]
    x0 = np.zeros(n_global)
    if family == "screw":
        x0[4] = pitch0
    if family != "prismatic" and origin0 is not None:
        origin0 = origin0 - (origin0 @ axis0) * axis0

    def residuals(x: np.ndarray) -> np.ndarray:
        axis, origin, pitch, offset, _ = _unpack(family, x, axis0, origin0, offset0)
        q = values(family, axis, origin, pitch, offset, obs, noise)
        pred = _poses(family, axis, origin, pitch, offset, q)
        dp = (obs[:, :3, 3] - pred[:, :3, 3]) / noise.position
        dr = vee(np.swapaxes(pred[:, :3, :3], 1, 2) @ obs[:, :3, :3]) / noise.rotation
        return np.concatenate([dp, dr], axis=1).reshape(-1)

    x, jac, r = _levenberg_marquardt(residuals, x0)
    axis, origin, pitch, offset, _ = _unpack(family, x, axis0, origin0, offset0)
    q = values(family, axis, origin, pitch, offset, obs, noise)
    return axis, origin, pitch, offset, q, _std(family, jac, r, n_global)


def _cauchy(r: np.ndarray) -> float:
    return float(_SCALE**2 * np.log1p((r / _SCALE) ** 2).sum())


def _jacobian(fun, x: np.ndarray, r: np.ndarray) -> np.ndarray:
    jac = np.empty((len(r), len(x)))
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = 1e-6
        jac[:, i] = (fun(x + dx) - r) / 1e-6
    return jac


def _levenberg_marquardt(fun, x, iterations: int = 20):
    """Robust (Cauchy, iteratively reweighted) Levenberg–Marquardt on small parameter
    vectors: normal equations, forward-difference Jacobian (scipy's solvers spend their
    time in SVDs of the tall Jacobian, which is slow under a loaded multi-threaded BLAS)."""
    r = fun(x)
    cost, lam = _cauchy(r), 1e-3
    jac = _jacobian(fun, x, r)
    for _ in range(iterations):
        w = 1.0 / (1.0 + (r / _SCALE) ** 2)
        h = jac.T @ (w[:, None] * jac)
        g = jac.T @ (w * r)
        step = np.linalg.solve(h + lam * (np.diag(np.diag(h)) + 1e-9 * np.eye(len(x))), -g)
        r_new = fun(x + step)
        cost_new = _cauchy(r_new)
        if cost_new < cost:
            x, r, lam = x + step, r_new, max(lam / 3, 1e-7)
            done = cost - cost_new < 1e-4 * cost
            cost = cost_new
            if done:
                break
            jac = _jacobian(fun, x, r)
        else:
            lam *= 4
            if lam > 1e8:
                break
    return x, jac, r


def _std(family, jac, r, n_global):
    w = 1.0 / (1.0 + (r / _SCALE) ** 2)
    # residuals are in units of the stated noise; a robust scale corrects a wrong statement
    scale = max((1.4826 * float(np.median(np.abs(r)))) ** 2, 1e-12)
    cov = np.linalg.pinv(jac.T @ (w[:, None] * jac)) * scale
    var = np.diag(cov)
    std = {"axis_deg": float(np.degrees(np.sqrt(max(var[0] + var[1], 0.0))))}
    if family != "prismatic":
        std["origin_m"] = float(np.sqrt(max(var[2] + var[3], 0.0)))
    if family == "screw":
        std["pitch"] = float(np.sqrt(max(var[4], 0.0)))
    return std
