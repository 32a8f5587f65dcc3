"""The accuracy of a decomposition: its distance error against the exact mesh distance at
sampled query points in free space around the mesh."""

from __future__ import annotations

from typing import Any

import coal
import numpy as np

from ._parts import bvh_of, hull_of

__all__ = ["measure_error"]


def _free_space(vertices: np.ndarray, tri: np.ndarray, area: np.ndarray, rng: Any) -> Any:
    """A test "is this point outside the mesh's solid", for meshes that need not be
    closed: the surface rasterised into voxels (edge ≈ 1/100 of the mesh) and thickened by
    one voxel, the enclosed
    voxels filled; free = neither surface nor enclosed (a hollow open to the outside, like
    a drawer, is free)."""
    from scipy.ndimage import binary_dilation, binary_fill_holes

    lo, hi = vertices.min(0), vertices.max(0)
    pitch = max(float((hi - lo).max()) / 100, 1e-4)
    lo = lo - 2 * pitch
    shape = np.ceil((hi - lo) / pitch).astype(int) + 3
    count = int(min(2e6, max(1e4, 20 * area.sum() / pitch**2)))
    face = rng.choice(len(tri), count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[face]
    surface_points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    grid = np.zeros(shape, dtype=bool)
    grid[tuple(((surface_points - lo) / pitch).astype(int).T)] = True
    solid = binary_fill_holes(binary_dilation(grid))  # dilated: no gaps to leak through

    def free(points: np.ndarray) -> np.ndarray:
        cell = np.floor((points - lo) / pitch).astype(int)
        inside = np.all((cell >= 0) & (cell < shape), axis=1)
        out = np.ones(len(points), dtype=bool)
        out[inside] = ~solid[tuple(cell[inside].T)]
        return out

    return free, pitch


def measure_error(
    vertices: np.ndarray,
    faces: np.ndarray,
    parts: list[np.ndarray],
    samples: int = 400,
    surface: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """d_parts − d_mesh [m] at ``samples`` query points in free space around the mesh
    (``parts``: vertex arrays of convex parts; ``surface``: more triangles, as a BVH):
    points on the surface pushed 2 voxels to 100 mm along either side of their face's
    normal, kept where they are outside the solid (inside hollows too, see
    :func:`_free_space`); distances exact (mesh as a triangle BVH, parts as hulls)."""
    rng = np.random.default_rng(0)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(normal, axis=1)
    good = area > 1e-12
    tri, normal, area = tri[good], normal[good] / area[good, None], area[good] / 2
    free, pitch = _free_space(vertices, tri, area, rng)
    points = np.zeros((0, 3))
    for _ in range(20):  # draw until there are enough free points
        n = 4 * samples
        face = rng.choice(len(tri), n, p=area / area.sum())
        u, v = rng.random((2, n))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        t = tri[face]
        p = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
        side = rng.choice([-1.0, 1.0], n)[:, None]
        p += side * normal[face] * rng.uniform(2 * pitch, max(0.1, 3 * pitch), n)[:, None]
        points = np.concatenate([points, p[free(p)]])
        if len(points) >= samples:
            break
    points = points[:samples]
    probe = coal.CollisionObject(coal.Sphere(1e-4))
    mesh = coal.CollisionObject(bvh_of(vertices, faces))
    convex = [coal.CollisionObject(hull_of(p)) for p in parts]
    if surface is not None and len(surface[1]):
        convex.append(coal.CollisionObject(bvh_of(*surface)))
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True
    errors = np.empty(len(points))
    for k, p in enumerate(points):
        probe.setTranslation(p)
        result.clear()
        exact = coal.distance(probe, mesh, request, result)
        approx = np.inf
        for c in convex:
            result.clear()
            approx = min(approx, coal.distance(probe, c, request, result))
        errors[k] = approx - exact
    return errors
