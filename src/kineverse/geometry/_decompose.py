"""Approximate convex decomposition of meshes (CoACD), cached on disk by content hash, with
its accuracy measured against the exact triangle-BVH distance."""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path as FilePath

import coal
import numpy as np

from .. import math as km
from ..errors import GeometryError

__all__ = ["Decomposition", "bvh_of", "decompose", "hull_of"]

#: CoACD's settings: concavity threshold and no remeshing (keeps thin walls thin).
COACD_SETTINGS = {"threshold": 0.05, "preprocess_mode": "off", "seed": 0}


@dataclass(frozen=True)
class Decomposition:
    """A mesh as convex parts (vertex arrays) and the measured error of the parts'
    distance against the exact mesh distance: ``errors`` [m] is d_parts − d_mesh at query
    points around the mesh (negative: the parts reach out further than the mesh)."""

    parts: tuple[np.ndarray, ...]
    errors: np.ndarray

    def error_percentiles(self) -> dict[str, float]:
        """|error| in mm: ``{"p50", "p99", "max"}``."""
        e = np.abs(self.errors) * 1e3
        if not len(e):
            return {"p50": 0.0, "p99": 0.0, "max": 0.0}
        return {
            "p50": float(np.percentile(e, 50)),
            "p99": float(np.percentile(e, 99)),
            "max": float(e.max()),
        }


def bvh_of(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def hull_of(vertices: np.ndarray, faces: np.ndarray | None = None) -> coal.ConvexBase:
    """The convex hull of a point set as a coal convex (qhull)."""
    if faces is None:  # a triangle fan is enough for qhull to see every point
        faces = np.array([[0, i, i + 1] for i in range(1, len(vertices) - 1)], dtype=np.int64)
    bvh = bvh_of(vertices, faces)
    bvh.buildConvexHull(True, "Qt")  # buildConvexRepresentation would not compute a hull
    return bvh.convex


def _cache_file(vertices: np.ndarray, faces: np.ndarray) -> FilePath:
    digest = hashlib.sha256()
    for item in (vertices.astype(float), faces.astype(np.int64)):
        digest.update(np.ascontiguousarray(item).tobytes())
    digest.update(repr(sorted(COACD_SETTINGS.items())).encode())
    digest.update(metadata.version("coacd").encode())
    return km.cache_dir().parent / "coacd" / f"{digest.hexdigest()[:32]}.npz"


def decompose(vertices: np.ndarray, faces: np.ndarray, *, name: str = "mesh") -> Decomposition:
    """The convex decomposition of a mesh and its measured error, from the disk cache
    (``$KINEVERSE_CACHE_DIR/coacd`` or ``~/.cache/kineverse/coacd``) or computed and stored.

    Raises:
        GeometryError: naming ``name`` if CoACD fails or returns no usable part.
    """
    path = _cache_file(vertices, faces)
    if path.exists():
        try:
            with np.load(path) as data:
                counts = data["counts"]
                points = np.split(data["points"], np.cumsum(counts)[:-1])
                return Decomposition(tuple(points), data["errors"])
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is recomputed
    parts = _run_coacd(vertices, faces, name)
    errors = measure_error(vertices, faces, parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
    with os.fdopen(fd, "wb") as f:
        np.savez(f, points=np.concatenate(parts), counts=[len(p) for p in parts], errors=errors)
    os.replace(tmp, path)
    return Decomposition(tuple(parts), errors)


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, name: str) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    try:
        found = coacd.run_coacd(
            coacd.Mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)),
            **COACD_SETTINGS,
        )
    except Exception as exc:  # CoACD raises plain RuntimeErrors
        raise GeometryError(f"convex decomposition of {name} failed: {exc}") from exc
    parts = []
    for points, _ in found:
        points = np.asarray(points, dtype=float)
        if len(points) >= 4 and np.linalg.matrix_rank(points - points.mean(0), tol=1e-9) == 3:
            parts.append(points)
    if not parts:
        raise GeometryError(f"convex decomposition of {name} gave no solid part")
    return parts


def measure_error(
    vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray], samples: int = 400
) -> np.ndarray:
    """d_parts − d_mesh [m] at ``samples`` query points: points on the surface pushed
    1–100 mm out along their face normals (free space next to the mesh, inside hollows
    too), distances exact (mesh as a triangle BVH, parts as convex hulls)."""
    rng = np.random.default_rng(0)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(normal, axis=1)
    good = area > 1e-12
    tri, normal, area = tri[good], normal[good] / area[good, None], area[good]
    face = rng.choice(len(tri), samples, p=area / area.sum())
    u, v = rng.random((2, samples))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[face]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    points += normal[face] * rng.uniform(0.001, 0.1, samples)[:, None]
    probe = coal.CollisionObject(coal.Sphere(1e-4))
    mesh = coal.CollisionObject(bvh_of(vertices, faces))
    convex = [coal.CollisionObject(hull_of(p)) for p in parts]
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True
    errors = np.empty(samples)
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
