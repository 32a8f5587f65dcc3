"""Coal geometry for the kinematics layer's shapes; meshes are loaded once and shared."""

from __future__ import annotations

from typing import Any, Literal

import coal
import numpy as np

from ..errors import GeometryError
from ..kinematics import Box, Capsule, Cylinder, Geometry, Mesh, Sphere

__all__ = ["MeshCache", "MeshMode"]

MeshMode = Literal["hull", "bvh"]


def _load(filename: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        loaded = trimesh.load(filename, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise GeometryError(f"cannot read mesh {filename}: {exc}") from exc
    vertices = np.asarray(getattr(loaded, "vertices", ()), dtype=float)
    faces = np.asarray(getattr(loaded, "faces", ()), dtype=np.int64)
    if vertices.ndim != 2 or len(vertices) < 4 or faces.ndim != 2 or len(faces) == 0:
        raise GeometryError(f"mesh {filename} is empty or has fewer than 4 vertices")
    if np.linalg.matrix_rank(vertices - vertices.mean(axis=0), tol=1e-9) < 3:
        raise GeometryError(f"mesh {filename} is degenerate (all vertices in a plane)")
    return vertices, faces


class MeshCache:
    """Coal geometries by (file, scale, mode): a file is read once for all bodies using it."""

    def __init__(self) -> None:
        self._raw: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._geometries: dict[tuple[str, tuple[float, ...], str], Any] = {}

    def __len__(self) -> int:
        return len(self._geometries)

    def geometry(self, geometry: Geometry, mode: MeshMode) -> Any:
        """The coal geometry of a primitive or a mesh (as a convex hull or a triangle BVH)."""
        if isinstance(geometry, Box):
            return coal.Box(*geometry.size)
        if isinstance(geometry, Sphere):
            return coal.Sphere(geometry.radius)
        if isinstance(geometry, Cylinder):
            return coal.Cylinder(geometry.radius, geometry.length)
        if isinstance(geometry, Capsule):
            return coal.Capsule(geometry.radius, geometry.length)
        if isinstance(geometry, Mesh):
            key = (geometry.filename, geometry.scale, mode)
            found = self._geometries.get(key)
            if found is None:
                found = self._geometries[key] = self._mesh(geometry, mode)
            return found
        raise GeometryError(f"no collision geometry for {type(geometry).__name__}")

    def geometries(self, geometry: Geometry, mode: MeshMode) -> list[Any]:
        """The coal geometries standing for ``geometry``: one, or a mesh's convex parts."""
        return [self.geometry(geometry, mode)]

    def _mesh(self, mesh: Mesh, mode: MeshMode) -> Any:
        raw = self._raw.get(mesh.filename)
        if raw is None:
            raw = self._raw[mesh.filename] = _load(mesh.filename)
        vertices, faces = raw
        vertices = vertices * np.asarray(mesh.scale)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(faces), len(vertices))
        bvh.addVertices(vertices)
        bvh.addTriangles(faces)
        bvh.endModel()
        if mode == "bvh":
            return bvh
        bvh.buildConvexHull(True, "Qt")  # buildConvexRepresentation would not compute a hull
        return bvh.convex
