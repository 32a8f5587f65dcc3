"""Coal geometry for the kinematics layer's shapes; meshes are loaded once and shared."""

from __future__ import annotations

from typing import Any, Literal, get_args

import coal
import numpy as np

from ..errors import GeometryError
from ..kinematics import Box, Capsule, Cylinder, Geometry, Mesh, Sphere
from ..kinematics import load_mesh as _load
from ._decompose import Decomposition, bvh_of, decompose, hull_of

__all__ = ["MeshCache", "MeshMode"]

#: How a mesh becomes coal geometry: its convex hull, a triangle BVH (exact), its convex
#: decomposition (CoACD parts), or ``auto``: the decomposition where its measured error
#: is within the cache's ``tolerance``, else the BVH.
MeshMode = Literal["hull", "bvh", "decomposition", "auto"]
MESH_MODES: tuple[str, ...] = get_args(MeshMode)


class MeshCache:
    """Coal geometries by (file, scale, mode): a file is read once for all bodies using it.

    ``tolerance`` [m]: the largest 99th-percentile distance error of a decomposition that
    ``"auto"`` accepts (2 mm by default); ``timeout`` [s]: how long CoACD may take per
    mesh (``"auto"`` uses the BVH where it takes longer or fails; None: no limit).
    """

    def __init__(self, *, tolerance: float = 0.002, timeout: float | None = 120.0) -> None:
        self.tolerance = tolerance
        self.timeout = timeout
        self._raw: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._geometries: dict[tuple[str, tuple[float, ...], str], list[Any]] = {}
        self._decompositions: dict[tuple[str, tuple[float, ...]], Decomposition] = {}

    def __len__(self) -> int:
        return len(self._geometries)

    def geometry(self, geometry: Geometry, mode: MeshMode) -> Any:
        """The coal geometry of a primitive or a mesh as one convex hull or triangle BVH
        (a decomposition has several parts: :meth:`geometries`)."""
        if mode not in ("hull", "bvh"):
            raise GeometryError(f"geometry() builds one hull or BVH, not {mode!r}: geometries()")
        return self.geometries(geometry, mode)[0]

    def geometries(self, geometry: Geometry, mode: MeshMode) -> list[Any]:
        """The coal geometries standing for ``geometry``: one, or a mesh's convex parts."""
        if mode not in MESH_MODES:
            raise GeometryError(f"unknown mesh mode {mode!r}; one of {MESH_MODES}")
        if isinstance(geometry, Box):
            return [coal.Box(*geometry.size)]
        if isinstance(geometry, Sphere):
            return [coal.Sphere(geometry.radius)]
        if isinstance(geometry, Cylinder):
            return [coal.Cylinder(geometry.radius, geometry.length)]
        if isinstance(geometry, Capsule):
            return [coal.Capsule(geometry.radius, geometry.length)]
        if isinstance(geometry, Mesh):
            key = (geometry.filename, geometry.scale, mode)
            found = self._geometries.get(key)
            if found is None:
                found = self._geometries[key] = self._mesh(geometry, mode)
            return found
        raise GeometryError(f"no collision geometry for {type(geometry).__name__}")

    def decomposition(self, mesh: Mesh) -> Decomposition:
        """The convex decomposition of ``mesh`` (scale applied) and its measured error;
        computed once per mesh content (CoACD, seconds for a furniture mesh) and cached on
        disk by content hash."""
        key = (mesh.filename, mesh.scale)
        found = self._decompositions.get(key)
        if found is None:
            vertices, faces = self._vertices(mesh)
            found = decompose(vertices, faces, name=mesh.filename, timeout=self.timeout)
            self._decompositions[key] = found
        return found

    def chosen_mode(self, mesh: Mesh, mode: MeshMode) -> MeshMode:
        """``mode``, with ``"auto"`` resolved for ``mesh`` (the BVH where the decomposition
        is not accurate enough, fails or takes longer than :attr:`timeout`)."""
        if mode != "auto":
            return mode
        try:
            decomposition = self.decomposition(mesh)
        except GeometryError:
            return "bvh"
        accurate = decomposition.error_percentiles()["p99"] <= self.tolerance * 1e3
        return "decomposition" if accurate else "bvh"

    def _vertices(self, mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
        raw = self._raw.get(mesh.filename)
        if raw is None:
            raw = self._raw[mesh.filename] = _load(mesh.filename)
        vertices, faces = raw
        return vertices * np.asarray(mesh.scale), faces

    def _mesh(self, mesh: Mesh, mode: MeshMode) -> list[Any]:
        mode = self.chosen_mode(mesh, mode)
        if mode == "decomposition":
            found = self.decomposition(mesh)
            surface = [bvh_of(*found.surface)] if len(found.surface[1]) else []
            return [hull_of(part) for part in found.parts] + surface
        vertices, faces = self._vertices(mesh)
        if mode == "bvh":
            return [bvh_of(vertices, faces)]
        return [hull_of(vertices, faces)]
