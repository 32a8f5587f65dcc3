"""Approximate convex decomposition of meshes, cached on disk by content hash, with its
accuracy measured against the exact triangle-BVH distance.

A mesh is welded and split into connected pieces first (:func:`pieces`): a closed convex
piece is its own hull, closed non-convex pieces go to CoACD, open or flat pieces (no
solid to decompose) stay triangles."""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path as FilePath

import numpy as np

from .. import math as km
from ..errors import GeometryError
from ._accuracy import measure_error
from ._coacd import COACD_SETTINGS, TimedOut, run_coacd
from ._parts import bvh_of, hull_of, pieces

__all__ = ["Decomposition", "bvh_of", "decompose", "hull_of"]

#: Changes whenever the method changes, so that older cache entries are not reused.
METHOD = "pieces-2"

_run_coacd = run_coacd  # module attribute: tests replace it


@dataclass(frozen=True)
class Decomposition:
    """A mesh as convex parts (vertex arrays), plus its open or flat pieces as triangles
    (``surface``: vertices, faces; empty for a closed mesh), and the measured error of
    their distance against the exact mesh distance: ``errors`` [m] is d_parts − d_mesh at
    query points around the mesh (negative: the parts reach out further than the mesh)."""

    parts: tuple[np.ndarray, ...]
    errors: np.ndarray
    surface: tuple[np.ndarray, np.ndarray] = field(
        default_factory=lambda: (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    )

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


def _cache_file(vertices: np.ndarray, faces: np.ndarray) -> FilePath:
    digest = hashlib.sha256()
    for item in (vertices.astype(float), faces.astype(np.int64)):
        digest.update(np.ascontiguousarray(item).tobytes())
    digest.update(repr(sorted(COACD_SETTINGS.items())).encode())
    digest.update(metadata.version("coacd").encode())
    digest.update(METHOD.encode())
    return km.cache_dir().parent / "coacd" / f"{digest.hexdigest()[:32]}.npz"


def _load(path: FilePath) -> Decomposition | None:
    try:
        with np.load(path) as data:
            counts = data["counts"]
            points = np.split(data["points"], np.cumsum(counts)[:-1]) if len(counts) else []
            surface = (data["surface_vertices"], data["surface_faces"].astype(np.int64))
            return Decomposition(tuple(points), data["errors"], surface)
    except (OSError, ValueError, KeyError):
        return None  # a damaged cache entry is recomputed


def decompose(
    vertices: np.ndarray, faces: np.ndarray, *, name: str = "mesh", timeout: float | None = None
) -> Decomposition:
    """The convex decomposition of a mesh and its measured error, from the disk cache
    (``$KINEVERSE_CACHE_DIR/coacd`` or ``~/.cache/kineverse/coacd``) or computed and stored.

    The mesh is welded and split into connected pieces: each closed convex piece is one
    part (its hull, exact), the closed non-convex pieces are decomposed by CoACD, the
    open or flat ones are kept as triangles (:attr:`Decomposition.surface`). CoACD runs
    in a child process, stopped after ``timeout`` seconds (None: no limit). A CoACD
    failure is cached too (beside the entry, with its reason): asking again raises the
    same error at once, unless the failure was a timeout and the new ``timeout`` is
    longer.

    Raises:
        GeometryError: naming ``name`` if the mesh has no closed piece (nothing to
            decompose: use its BVH), or CoACD fails, takes too long or returns no
            usable part.
    """
    path = _cache_file(vertices, faces)
    if path.exists() and (found := _load(path)) is not None:
        return found
    split = pieces(vertices, faces)
    if not split.convex and not len(split.solid[1]):
        raise GeometryError(
            f"convex decomposition of {name}: no closed piece (the mesh is open or flat "
            "surfaces only); use its triangle BVH (mesh mode 'bvh')"
        )
    parts = list(split.convex)
    if len(split.solid[1]):
        failed = path.with_suffix(".failed")
        if failed.exists():
            reason, _, limit = failed.read_text().partition("\n")
            if not limit or (timeout is not None and timeout <= float(limit)):
                raise GeometryError(f"convex decomposition of {name} failed (cached): {reason}")
        try:
            parts += _run_coacd(*split.solid, name, timeout)
        except GeometryError as exc:
            path.parent.mkdir(parents=True, exist_ok=True)
            limit = f"\n{exc.seconds}" if isinstance(exc, TimedOut) else ""
            failed.write_text(f"{exc}{limit}")
            raise
        failed.unlink(missing_ok=True)
    errors = measure_error(vertices, faces, parts, surface=split.surface)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
    with os.fdopen(fd, "wb") as f:
        np.savez(
            f,
            points=np.concatenate(parts) if parts else np.zeros((0, 3)),
            counts=[len(p) for p in parts],
            errors=errors,
            surface_vertices=split.surface[0],
            surface_faces=split.surface[1],
        )
    os.replace(tmp, path)
    return Decomposition(tuple(parts), errors, split.surface)
