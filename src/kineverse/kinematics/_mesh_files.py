"""Reading mesh files (OBJ, STL, DAE, PLY, ... through trimesh) into vertices and
triangles: the one mesh loader the geometry, simulation and other layers share."""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from .._extras import require
from ..errors import GeometryError
from ._types import Mesh

__all__ = ["MeshData", "load_mesh"]


class MeshData(NamedTuple):
    """A triangle mesh: ``vertices`` (n, 3) float and ``faces`` (m, 3) vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


def load_mesh(source: str | os.PathLike[str] | Mesh) -> MeshData:
    """The vertices and triangles of a mesh file, or of a :class:`Mesh` with its
    ``scale`` applied. Every format trimesh reads works (DAE needs pycollada); a file
    holding a scene is merged into one mesh in the file's frame.

    Raises:
        GeometryError: the file cannot be read, is empty, has fewer than 4 vertices or
            is degenerate (all vertices in a plane); the message names the file.
        MissingExtraError: trimesh is not installed.
    """
    filename = source.filename if isinstance(source, Mesh) else os.fspath(source)
    require("mesh loading", "meshes", "trimesh")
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
    if isinstance(source, Mesh):
        vertices = vertices * np.asarray(source.scale)
    return MeshData(vertices, faces)
