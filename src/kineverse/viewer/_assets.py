"""The viewer's geometry for the browser, made once: GLB documents of the visual shapes,
kept in memory and on disk by the content of their mesh files (a second start, or
another viewer of the same meshes, reads them back instead of converting again), and
triangle arrays of the collision shapes."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import threading
import warnings
from importlib import metadata
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ..errors import GeometryError
from ..kinematics import Geometry, Mesh
from ._glb import glb_of, glb_of_parts, load_file, parts_of, triangles_of

__all__ = ["DISPLAY_FACES", "AssetCache", "default_cache_dir"]

#: Changes whenever the conversion does, so old cache entries are not used.
FORMAT = b"kineverse-glb-4"
#: Triangles a mesh file is drawn with at most unless ``full`` (more are simplified).
DISPLAY_FACES = 20_000
SELF_CONTAINED = (".stl", ".ply", ".glb")


def default_cache_dir() -> FilePath:
    """``$KINEVERSE_CACHE_DIR/glb`` or ``~/.cache/kineverse/glb`` (beside the C code cache)."""
    return km.cache_dir().parent / "glb"


class AssetCache:
    """GLB bytes and triangle arrays of the shapes' geometry.

    Each mesh file is read and converted once: the GLB goes to ``directory`` (default:
    :func:`default_cache_dir`; ``disk=False``: memory only) under the SHA-256 of the
    file's bytes, its scale and the converter's version; for formats that refer to other
    files (OBJ's materials, Collada's textures) the names, sizes and times of the files
    beside it count too. A missing or unreadable mesh file warns once and draws nothing
    (a viewer should show the rest of the scene).

    A mesh file of more than ``faces`` triangles (default :data:`DISPLAY_FACES`) is drawn
    simplified to about that many (quadric decimation, each part of the file to its share;
    textured files excepted); ``full=True`` draws every triangle. :meth:`merged_glb` puts
    the shapes of rigidly connected frames in one mesh (one draw call instead of one each).
    """

    def __init__(
        self,
        directory: str | os.PathLike | None = None,
        *,
        disk: bool = True,
        full: bool = False,
        faces: int = DISPLAY_FACES,
    ) -> None:
        #: Where GLB documents are kept (None: in memory only).
        self.directory: FilePath | None = (
            None if not disk else FilePath(directory) if directory else default_cache_dir()
        )
        #: Triangles per mesh file at most (None: every triangle).
        self.faces: int | None = None if full else int(faces)
        self._parts: dict[tuple, list | None] = {}
        self._merged: dict[str, tuple[bytes | None, list[int]]] = {}
        self._digests: dict[tuple, str | None] = {}
        self._files: dict[str, Any] = {}
        self._glb: dict[tuple, bytes | None] = {}
        self._triangles: dict[tuple, tuple[np.ndarray, np.ndarray] | None] = {}
        self._lock = threading.Lock()
        #: Mesh files parsed, and GLB documents read back from the disk cache.
        self.files_read = 0
        self.disk_hits = 0

    def _file(self, filename: str) -> Any:
        found = self._files.get(filename)
        if found is None and not filename:  # a mirror's guard dropped it: warned there
            found = self._files[filename] = False
        elif found is None:
            try:
                found = load_file(filename)
            except GeometryError as exc:
                warnings.warn(f"viewer: {exc}; drawing nothing for it", RuntimeWarning, 3)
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
                self._glb[key] = self._cached_glb(geometry, key)
            return self._glb[key]

    def _cached_glb(self, geometry: Geometry, key: tuple) -> bytes | None:
        stored = self._disk_file(geometry, key)
        if stored is not None:
            try:
                data = stored.read_bytes()
                self.disk_hits += 1
                return data
            except OSError:
                pass
        if isinstance(geometry, Mesh):
            loaded = self._file(geometry.filename)
            if loaded is None:
                return None
            data = glb_of(geometry, loaded, self.faces)
        else:
            data = glb_of(geometry, faces=self.faces)
        if stored is not None:
            _write(stored, data)
        return data

    def _disk_file(self, geometry: Geometry, key: tuple) -> FilePath | None:
        digest = self._digest(geometry, key)
        if self.directory is None or digest is None:
            return None
        return self.directory / f"{digest[:40]}.glb"

    def _digest(self, geometry: Geometry, key: tuple) -> str | None:
        """SHA-256 of what the geometry's GLB is made from (None: unreadable file)."""
        if key not in self._digests:
            self._digests[key] = self._hash(geometry, key)
        return self._digests[key]

    def _hash(self, geometry: Geometry, key: tuple) -> str | None:
        what = repr(geometry.scale) if isinstance(geometry, Mesh) else repr(key)
        digest = hashlib.sha256(FORMAT + _trimesh_version() + f"{what}|{self.faces}".encode())
        if isinstance(geometry, Mesh):
            try:
                digest.update(FilePath(geometry.filename).read_bytes())
            except OSError:
                return None  # unreadable: reported by the conversion
            if not geometry.filename.lower().endswith(SELF_CONTAINED):
                folder = os.path.dirname(geometry.filename) or "."
                for entry in sorted(os.scandir(folder), key=lambda e: e.name):
                    if entry.is_file():
                        stat = entry.stat()
                        digest.update(f"{entry.name}:{stat.st_size}:{stat.st_mtime_ns}".encode())
        return digest.hexdigest()

    def merged_glb(
        self, shapes: list[tuple[Geometry, np.ndarray]]
    ) -> tuple[bytes | None, list[int]]:
        """One GLB document of ``shapes`` ((geometry, T_node_shape) pairs) in one mesh
        coloured per vertex, and the indices of the shapes it leaves out (textured files,
        files that are no triangle mesh: draw them with :meth:`glb`). Kept in memory and on
        disk under the hash of the geometries' sources and the poses, so a later start
        reads no mesh file. The document is None if no shape could go in."""
        digest = hashlib.sha256(FORMAT + b"merged")
        for geometry, T in shapes:
            found = self._digest(geometry, self._key(geometry))
            digest.update(f"{found}|".encode() + np.round(np.asarray(T, float), 9).tobytes())
        name = digest.hexdigest()[:40]
        with self._lock:
            if name in self._merged:
                return self._merged[name]
        found_on_disk = self._read_merged(name)
        if found_on_disk is not None:
            result = found_on_disk
        else:
            parts, alone = [], []
            for i, (geometry, T) in enumerate(shapes):
                mine = self._parts_of(geometry)
                if mine is None:
                    alone.append(i)
                for part in mine or ():
                    part = part.copy()
                    part.apply_transform(np.asarray(T, dtype=float))
                    parts.append(part)
            result = (glb_of_parts(parts) if parts else None, alone)
            if self.directory is not None:
                _write(self.directory / f"{name}.json", json.dumps(alone).encode())
                if result[0] is not None:
                    _write(self.directory / f"{name}.glb", result[0])
        with self._lock:
            self._merged[name] = result
        return result

    def _read_merged(self, name: str) -> tuple[bytes | None, list[int]] | None:
        if self.directory is None:
            return None
        try:
            alone = json.loads((self.directory / f"{name}.json").read_bytes())
            glb = self.directory / f"{name}.glb"
            data = glb.read_bytes() if glb.is_file() else None
        except (OSError, ValueError):
            return None
        self.disk_hits += 1
        return data, [int(i) for i in alone]

    def _parts_of(self, geometry: Geometry) -> list | None:
        key = self._key(geometry)
        with self._lock:
            if key not in self._parts:
                if isinstance(geometry, Mesh):
                    loaded = self._file(geometry.filename)
                    found = None if loaded is None else parts_of(geometry, loaded, self.faces)
                else:
                    found = parts_of(geometry, faces=self.faces)
                self._parts[key] = found
            return self._parts[key]

    def triangles(self, geometry: Geometry) -> tuple[np.ndarray, np.ndarray] | None:
        """(vertices (n, 3) float32, faces (m, 3) uint32) of the scaled geometry."""
        key = self._key(geometry)
        with self._lock:
            if key not in self._triangles:
                if isinstance(geometry, Mesh):
                    loaded = self._file(geometry.filename)
                    found = None if loaded is None else triangles_of(geometry, loaded)
                else:
                    found = triangles_of(geometry)
                self._triangles[key] = found
            return self._triangles[key]


def _trimesh_version() -> bytes:
    try:
        return metadata.version("trimesh").encode()
    except metadata.PackageNotFoundError:
        return b"?"


def _write(path: FilePath, data: bytes) -> None:
    """Write atomically (parallel viewers may write the same entry); a cache that cannot
    be written is only slower."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError:
        pass
