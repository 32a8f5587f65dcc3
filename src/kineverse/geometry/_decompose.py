"""Approximate convex decomposition of meshes (CoACD), cached on disk by content hash, with
its accuracy measured against the exact triangle-BVH distance."""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path as FilePath
from typing import Any

import coal
import numpy as np

from .. import math as km
from ..errors import GeometryError

__all__ = ["Decomposition", "bvh_of", "decompose", "hull_of"]

#: CoACD's settings: concavity threshold 0.02, no remeshing (keeps thin walls thin) and a
#: smaller tree search than CoACD's default (the IAI kitchen's 0.6 m drawer: 32 parts in
#: 13 s, distance error p99 0.18 mm; with threshold 0.05: 11 parts, p99 6.8 mm).
COACD_SETTINGS = {
    "threshold": 0.02,
    "preprocess_mode": "off",
    "mcts_iterations": 60,
    "mcts_nodes": 10,
    "resolution": 1000,
    "seed": 0,
}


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


def decompose(
    vertices: np.ndarray, faces: np.ndarray, *, name: str = "mesh", timeout: float | None = None
) -> Decomposition:
    """The convex decomposition of a mesh and its measured error, from the disk cache
    (``$KINEVERSE_CACHE_DIR/coacd`` or ``~/.cache/kineverse/coacd``) or computed and stored.

    CoACD runs in a child process, stopped after ``timeout`` seconds (None: no limit). A
    failure is cached too (beside the entry, with its reason): asking again raises the
    same error at once, unless the failure was a timeout and the new ``timeout`` is
    longer.

    Raises:
        GeometryError: naming ``name`` if CoACD fails, takes too long or returns no
            usable part.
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
    failed = path.with_suffix(".failed")
    if failed.exists():
        reason, _, limit = failed.read_text().partition("\n")
        if not limit or (timeout is not None and timeout <= float(limit)):
            raise GeometryError(f"convex decomposition of {name} failed (cached): {reason}")
    try:
        parts = _run_coacd(vertices, faces, name, timeout)
    except GeometryError as exc:
        path.parent.mkdir(parents=True, exist_ok=True)
        limit = f"\n{exc.seconds}" if isinstance(exc, _TimedOut) else ""
        failed.write_text(f"{exc}{limit}")
        raise
    errors = measure_error(vertices, faces, parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
    with os.fdopen(fd, "wb") as f:
        np.savez(f, points=np.concatenate(parts), counts=[len(p) for p in parts], errors=errors)
    os.replace(tmp, path)
    failed.unlink(missing_ok=True)
    return Decomposition(tuple(parts), errors)


class _TimedOut(GeometryError):
    """CoACD did not finish within ``seconds``."""

    def __init__(self, message: str, seconds: float) -> None:
        super().__init__(message)
        self.seconds = seconds


def _coacd_parts(vertices: np.ndarray, faces: np.ndarray, settings: dict) -> list[np.ndarray]:
    """CoACD's convex parts' vertices (run in a child process: CoACD can crash on
    non-manifold input, which must not take the caller's process down)."""
    import coacd

    coacd.set_log_level("error")
    found = coacd.run_coacd(coacd.Mesh(vertices, faces), **settings)
    return [np.asarray(points, dtype=float) for points, _ in found]


def _child(connection: Any, vertices: np.ndarray, faces: np.ndarray, settings: dict) -> None:
    try:
        connection.send(("ok", _coacd_parts(vertices, faces, settings)))
    except Exception as exc:  # CoACD raises plain RuntimeErrors
        connection.send(("error", str(exc)))
    finally:
        connection.close()


def _in_child(
    vertices: np.ndarray, faces: np.ndarray, settings: dict, timeout: float | None
) -> list[np.ndarray]:
    """CoACD in a forked child process (spawn would import the caller's main script
    again), killed after ``timeout`` seconds."""
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(  # type: ignore[attr-defined]
        target=_child, args=(send, vertices, faces, settings), daemon=True
    )
    child.start()
    send.close()
    try:
        if not receive.poll(timeout):
            raise TimeoutError
        kind, value = receive.recv()
    except EOFError:
        raise RuntimeError("CoACD crashed") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
    if kind != "ok":
        raise RuntimeError(value)
    return value


def _run_coacd(
    vertices: np.ndarray, faces: np.ndarray, name: str, timeout: float | None = None
) -> list[np.ndarray]:
    """CoACD with :data:`COACD_SETTINGS`; if it fails or crashes, once more with its
    manifold preprocessing (remeshing) switched on; ``timeout`` [s] for both together."""
    import time

    args = (np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64))
    problems = []
    found: list[np.ndarray] = []
    end = None if timeout is None else time.monotonic() + timeout
    for settings in (COACD_SETTINGS, {**COACD_SETTINGS, "preprocess_mode": "on"}):
        left = None if end is None else max(end - time.monotonic(), 0.0)
        try:
            found = _in_child(*args, settings, left)
            break
        except TimeoutError:
            assert timeout is not None
            raise _TimedOut(
                f"convex decomposition of {name} took longer than {timeout:g} s; "
                "give it more time (MeshCache(timeout=...)) or use the BVH",
                timeout,
            ) from None
        except RuntimeError as exc:
            problems.append(f"{exc} (preprocess {settings['preprocess_mode']})")
    else:
        raise GeometryError(f"convex decomposition of {name} failed: {'; '.join(problems)}")
    parts = [
        p for p in found if len(p) >= 4 and np.linalg.matrix_rank(p - p.mean(0), tol=1e-9) == 3
    ]
    if not parts:
        raise GeometryError(f"convex decomposition of {name} gave no solid part")
    return parts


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
    vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray], samples: int = 400
) -> np.ndarray:
    """d_parts − d_mesh [m] at ``samples`` query points in free space around the mesh:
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
