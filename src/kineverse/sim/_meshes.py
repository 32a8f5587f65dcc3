"""Meshes for MuJoCo: every format the project reads (OBJ, STL, DAE, ...) becomes a binary
STL asset, read once per file through the geometry layer's mesh loading."""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError
from ..kinematics import Mesh, load_mesh

__all__ = ["MeshAssets", "MeshFiles"]


def _stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL: 80-byte header, triangle count, then normal + 3 vertices + 2 bytes each."""
    tri = vertices[faces].astype("<f4")
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    record = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    record["n"], record["v"] = normals, tri
    return b"kineverse".ljust(80, b" ") + np.uint32(len(tri)).tobytes() + record.tobytes()


class MeshFiles:
    """Mesh files read once as binary STL (or the reason they cannot be), shared by every
    scene built with it: a rebuilt scene reads no file again."""

    def __init__(self) -> None:
        self._stl: dict[str, bytes | GeometryError] = {}

    def stl(self, filename: str) -> bytes:
        """The file's triangles as binary STL; raises the cached :class:`GeometryError`."""
        found = self._stl.get(filename)
        if found is None:
            try:
                found = _stl(*load_mesh(filename))
            except GeometryError as exc:
                found = exc
            self._stl[filename] = found
        if isinstance(found, GeometryError):
            raise found
        return found


class MeshAssets:
    """MuJoCo mesh assets by (file, scale): ``name(mesh)`` registers one and returns its
    asset name (None if the file cannot be read or is degenerate, with the reason kept in
    :attr:`skipped`); :attr:`assets` maps asset file names to STL bytes for
    ``MjModel.from_xml_string(xml, assets)``. ``files`` caches the files' contents."""

    def __init__(self, files: MeshFiles | None = None) -> None:
        self.files = files or MeshFiles()
        self.assets: dict[str, bytes] = {}
        self.meshes: dict[str, tuple[str, tuple[float, ...]]] = {}
        self.skipped: dict[str, str] = {}
        self._names: dict[tuple[str, tuple[float, ...]], str | None] = {}
        self._files: dict[str, str | None] = {}

    def name(self, mesh: Mesh) -> str | None:
        key = (mesh.filename, mesh.scale)
        if key not in self._names:
            file = self._file(mesh.filename)
            name = None if file is None else f"mesh{len(self.meshes)}"
            if name is not None and file is not None:
                self.meshes[name] = (file, mesh.scale)
            self._names[key] = name
        return self._names[key]

    def _file(self, filename: str) -> str | None:
        if filename not in self._files:
            try:
                stl = self.files.stl(filename)
            except GeometryError as exc:
                self.skipped[filename] = str(exc)
                self._files[filename] = None
            else:
                file = f"f{len(self.assets)}.stl"
                self.assets[file] = stl
                self._files[filename] = file
        return self._files[filename]
