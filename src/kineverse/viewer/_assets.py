"""Visual and collision geometry for the browser: every mesh file is read once and kept,
as GLB bytes (visuals, with the file's own materials) and as plain triangles (collision
overlays), keyed by file, scale and colour."""

from __future__ import annotations

import io
import threading
import warnings
from typing import Any

import numpy as np

from ..errors import GeometryError
from ..kinematics import Box, Capsule, Cylinder, Geometry, Mesh, Sphere

__all__ = ["AssetCache"]

#: RGB of primitives without a material of their own (URDF colours are not in the model).
PRIMITIVE_RGB = (176, 184, 196)


def _primitive(geometry: Geometry) -> Any:
    import trimesh

    if isinstance(geometry, Box):
        return trimesh.creation.box(extents=geometry.size)
    if isinstance(geometry, Cylinder):
        return trimesh.creation.cylinder(geometry.radius, geometry.length, sections=32)
    if isinstance(geometry, Sphere):
        return trimesh.creation.icosphere(subdivisions=3, radius=geometry.radius)
    if isinstance(geometry, Capsule):
        return trimesh.creation.capsule(height=geometry.length, radius=geometry.radius)
    raise GeometryError(f"the viewer cannot draw a {type(geometry).__name__}")


def _load(filename: str) -> Any:
    import trimesh

    try:
        return trimesh.load(filename, process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise GeometryError(f"cannot read mesh {filename}: {exc}") from exc


class AssetCache:
    """GLB bytes and triangle arrays of the shapes' geometry; each file is read once.

    A missing or unreadable mesh file warns once and draws nothing (a viewer should show
    the rest of the scene)."""

    def __init__(self) -> None:
        self._files: dict[str, Any] = {}
        self._glb: dict[tuple, bytes | None] = {}
        self._triangles: dict[tuple, tuple[np.ndarray, np.ndarray] | None] = {}
        self._lock = threading.Lock()
        #: Number of mesh files read from disk.
        self.files_read = 0

    def _file(self, filename: str) -> Any:
        found = self._files.get(filename)
        if found is None:
            try:
                found = _load(filename)
            except GeometryError as exc:
                warnings.warn(f"viewer: {exc}; drawing nothing for it", RuntimeWarning, 2)
                found = False
            self._files[filename] = found
            self.files_read += 1
        return found if found is not False else None

    def _key(self, geometry: Geometry) -> tuple:
        if isinstance(geometry, Mesh):
            return ("mesh", geometry.filename, geometry.scale)
        return (type(geometry).__name__, *vars(geometry).values())

    def glb(self, geometry: Geometry) -> bytes | None:
        """The geometry as a GLB document (scaled), None if it cannot be drawn."""
        key = self._key(geometry)
        with self._lock:
            if key not in self._glb:
                self._glb[key] = self._make_glb(geometry)
            return self._glb[key]

    def _make_glb(self, geometry: Geometry) -> bytes | None:
        import trimesh

        if isinstance(geometry, Mesh):
            loaded = self._file(geometry.filename)
            if loaded is None:
                return None
            scene = trimesh.Scene(loaded) if isinstance(loaded, trimesh.Trimesh) else loaded
            scene = scene.copy()
            if geometry.scale != (1.0, 1.0, 1.0):
                scene.apply_transform(np.diag([*geometry.scale, 1.0]))
        else:
            mesh = _primitive(geometry)
            mesh.visual.face_colors = (*PRIMITIVE_RGB, 255)
            scene = trimesh.Scene(mesh)
        out = io.BytesIO()
        scene.export(out, file_type="glb")
        return out.getvalue()

    def triangles(self, geometry: Geometry) -> tuple[np.ndarray, np.ndarray] | None:
        """(vertices (n, 3) float32, faces (m, 3) uint32) of the scaled geometry."""
        key = self._key(geometry)
        with self._lock:
            if key not in self._triangles:
                self._triangles[key] = self._make_triangles(geometry)
            return self._triangles[key]

    def _make_triangles(self, geometry: Geometry) -> tuple[np.ndarray, np.ndarray] | None:
        import trimesh

        if isinstance(geometry, Mesh):
            loaded = self._file(geometry.filename)
            if loaded is None:
                return None
            mesh: Any = loaded.to_geometry() if isinstance(loaded, trimesh.Scene) else loaded
            if isinstance(mesh, trimesh.Scene):  # older trimesh
                mesh = mesh.dump(concatenate=True)
            vertices = np.asarray(mesh.vertices) * np.asarray(geometry.scale)
        else:
            mesh = _primitive(geometry)
            vertices = np.asarray(mesh.vertices)
        return vertices.astype(np.float32), np.asarray(mesh.faces, dtype=np.uint32)
