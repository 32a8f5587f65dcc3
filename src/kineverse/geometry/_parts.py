"""Coal shapes from vertex arrays, and a mesh split into the pieces a decomposition treats
differently: convex solids, non-convex solids and open surfaces."""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np

__all__ = ["Pieces", "bvh_of", "hull_of", "pieces"]

#: Vertices closer than this are one vertex when a mesh is welded [m].
WELD = 1e-9
#: A closed piece is convex where its volume is within this share of its hull's.
CONVEX_TOLERANCE = 1e-6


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


class Pieces(NamedTuple):
    """A welded mesh's connected pieces: the vertices of each convex closed piece (its
    hull is the piece), the closed non-convex pieces as one mesh (for CoACD), and the
    open or flat pieces as one mesh (no solid to decompose: kept as triangles). A mesh is
    ``(vertices, faces)``, possibly empty."""

    convex: list[np.ndarray]
    solid: tuple[np.ndarray, np.ndarray]
    surface: tuple[np.ndarray, np.ndarray]


def pieces(vertices: np.ndarray, faces: np.ndarray) -> Pieces:
    """Split a mesh into :class:`Pieces`. Furniture meshes are often "triangle soups" of
    boxes (every face with its own vertices): welded, each box is one closed convex
    piece, represented exactly by its hull."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, first, index = np.unique(
        np.round(np.asarray(vertices, dtype=float) / WELD), axis=0, return_index=True,
        return_inverse=True,
    )  # fmt: skip
    points = np.asarray(vertices, dtype=float)[first]
    tri = index.reshape(-1)[np.asarray(faces, dtype=np.int64)]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    n_f = len(tri)
    # faces are neighbours across an edge that exactly two faces share (boxes touching
    # along an edge or in a corner stay separate pieces)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, edge, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    edge = edge.reshape(-1)
    order = np.argsort(edge, kind="stable")
    face = np.tile(np.arange(n_f), 3)[order]
    pair = np.nonzero((counts == 2)[edge[order]][:-1] & (np.diff(edge[order]) == 0))[0]
    graph = coo_matrix((np.ones(len(pair)), (face[pair], face[pair + 1])), shape=(n_f, n_f)).tocsr()
    count, label = connected_components(graph, directed=False)
    convex: list[np.ndarray] = []
    solid, surface = [], []
    for c in range(count):
        piece = tri[label == c]
        if not _closed(piece):
            surface.append(piece)
        elif _convex(points, piece):
            convex.append(points[np.unique(piece)])
        else:
            solid.append(piece)
    return Pieces(convex, _mesh(points, solid), _mesh(points, surface))


def _closed(tri: np.ndarray) -> bool:
    """Every edge in exactly two faces, once in each direction (closed, consistently
    oriented)."""
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    if len(np.unique(directed, axis=0)) != len(directed):
        return False
    undirected, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    return bool(len(undirected) and (counts == 2).all())


def _convex(points: np.ndarray, tri: np.ndarray) -> bool:
    """A closed piece whose volume is its hull's."""
    from scipy.spatial import ConvexHull, QhullError

    p = points[tri]
    volume = abs(float(np.einsum("ki,ki->k", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) / 6)
    try:
        hull = ConvexHull(points[np.unique(tri)]).volume
    except (QhullError, ValueError):
        return False  # flat
    return bool(hull > 0 and hull - volume <= CONVEX_TOLERANCE * hull)


def _mesh(points: np.ndarray, groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The faces of some pieces as one mesh with only their vertices."""
    if not groups:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    tri = np.concatenate(groups)
    used, local = np.unique(tri, return_inverse=True)
    return points[used], local.reshape(-1, 3).astype(np.int64)
