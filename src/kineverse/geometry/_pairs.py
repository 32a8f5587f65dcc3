"""Results of pair queries, and the incremental exact queries of many body pairs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np

from ..model import Path

__all__ = ["ClosestPoints", "Contact", "PairQueries"]


@dataclass(frozen=True, eq=False)
class ClosestPoints:
    """The closest points of two bodies. ``distance`` is signed (negative: penetration
    depth); ``normal`` is the unit vector from body b to body a (zero where it is undefined:
    two meshes touching in a point); points are in the world frame, ``local_a``/``local_b``
    in the bodies' own frames."""

    body_a: Path
    body_b: Path
    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    local_a: np.ndarray
    local_b: np.ndarray


@dataclass(frozen=True, eq=False)
class Contact:
    """A contact of two penetrating bodies: ``depth`` ≥ 0, a ``point`` in the world frame
    and the ``normal`` from body b to body a."""

    body_a: Path
    body_b: Path
    depth: float
    point: np.ndarray
    normal: np.ndarray


@dataclass
class _PairRecord:
    """The last result of a pair: T_a⁻¹T_b (3×4) of its last exact query, the result in
    the bodies' frames and in the world for the poses ``T_a``, ``T_b`` it was made for."""

    rel: np.ndarray
    distance: float
    local_a: np.ndarray
    local_b: np.ndarray
    normal_a: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    T_a: np.ndarray
    T_b: np.ndarray
    cp: ClosestPoints | None = None

    def result(self, pair: tuple[Path, Path]) -> ClosestPoints:
        if self.cp is None:
            self.cp = ClosestPoints(
                pair[0],
                pair[1],
                self.distance,
                self.point_a,
                self.point_b,
                self.normal,
                self.local_a,
                self.local_b,
            )
        return self.cp


@dataclass(frozen=True)
class Layout:
    """Bodies in a fixed order with their coal objects: body i owns the objects
    ``starts[i]:starts[i] + counts[i]`` of ``objects``."""

    paths: list[Path]
    objects: list[Any]
    starts: np.ndarray
    counts: np.ndarray


def object_pairs(
    layout: Layout,
    ii: np.ndarray,
    jj: np.ndarray,
    lo: np.ndarray | None = None,
    hi: np.ndarray | None = None,
    within: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The object pairs (oa, ob) of the body pairs (ii[k], jj[k]) and their k; with world
    AABBs (``lo``, ``hi`` per object) only those whose boxes are closer than ``within``
    (a body of several convex parts only queries the parts that can be that close).
    ``complete[k]``: no object pair of body pair k was left out (its minimum is exact
    even if it is not closer than ``within``)."""
    ca, cb = layout.counts[ii], layout.counts[jj]
    sizes = ca * cb
    k = np.repeat(np.arange(len(ii)), sizes)
    r = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    oa = layout.starts[ii][k] + r // cb[k]
    ob = layout.starts[jj][k] + r % cb[k]
    if lo is not None and hi is not None and np.isfinite(within) and len(k) > len(ii):
        gap = np.maximum(lo[oa] - hi[ob], lo[ob] - hi[oa]).max(axis=1)
        keep = gap < within
        oa, ob, k = oa[keep], ob[keep], k[keep]
        complete = np.bincount(k, minlength=len(ii)) == sizes
    else:
        complete = np.ones(len(ii), dtype=bool)
    return oa, ob, k, complete


class PairQueries:
    """Exact distances of body pairs, incremental over calls (see :meth:`query`)."""

    def __init__(self) -> None:
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self.result = coal.DistanceResult()
        self.records: dict[tuple[Path, Path], _PairRecord] = {}

    def keep(self, bodies: set[Path]) -> None:
        """Forget the pairs of bodies that are gone."""
        self.records = {k: v for k, v in self.records.items() if k[0] in bodies and k[1] in bodies}

    def exact(
        self, objects: Sequence[Any], oa: np.ndarray, ob: np.ndarray, k: np.ndarray, n: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The smallest distance over the object pairs (oa, ob) of each body pair k < n, in
        one loop: distances (inf where no object pair was given), world witness points on
        a and on b, unit normals from b to a."""
        d = np.full(n, np.inf)
        pa, pb, normal = np.zeros((3, n, 3))
        res, request, distance = self.result, self.request, coal.distance
        best = d.tolist()
        for a, b, kk in zip(oa.tolist(), ob.tolist(), k.tolist(), strict=True):
            res.clear()
            dk = distance(objects[a], objects[b], request, res)
            if dk < best[kk]:
                best[kk] = dk
                pa[kk] = res.getNearestPoint1()
                pb[kk] = res.getNearestPoint2()
                normal[kk] = res.normal
        d[:] = best
        # coal's normal points from the first object to the second; for meshes (BVH)
        # coal leaves it unset (garbage), so it comes from the witness points there:
        # b → a is pa − pb when apart, pb − pa when penetrating
        normal = -normal
        valid = np.abs(np.linalg.norm(normal, axis=1) - 1.0) < 1e-6
        if not valid.all():
            gap = (pa - pb) * np.where(d < 0, -1.0, 1.0)[:, None]
            length = np.linalg.norm(gap, axis=1, keepdims=True)
            derived = np.divide(gap, length, out=np.zeros_like(gap), where=length > 1e-12)
            normal[~valid] = derived[~valid]
        return d, pa, pb, normal

    def query(
        self,
        layout: Layout,
        poses: Sequence[np.ndarray],
        ii: np.ndarray,
        jj: np.ndarray,
        distance: float,
        aabbs: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[ClosestPoints]:
        """The closest points of the body pairs (ii[k], jj[k]) closer than ``distance``
        (``poses[i]``: T_world_body of body i).

        A pair whose bodies did not move since its last query returns that result; a pair
        whose relative pose is unchanged (to 1e-12) carries it along with the bodies
        (distance, witness points and normal are invariant in the bodies' frames under a
        common rigid motion); every other pair gets an exact query. The exact queries run
        in one tight loop, the frame changes for all pairs at once in numpy.
        """
        if len(ii) == 0:
            return []
        il, jl = ii.tolist(), jj.tolist()
        paths = layout.paths
        keys = [(paths[i], paths[j]) for i, j in zip(il, jl, strict=True)]
        records = [self.records.get(key) for key in keys]
        out: list[ClosestPoints] = []
        moved = []
        for k, r in enumerate(records):
            if r is not None and r.T_a is poses[il[k]] and r.T_b is poses[jl[k]]:
                if r.distance < distance:  # neither body moved
                    out.append(r.result(keys[k]))
            else:
                moved.append(k)
        if not moved:
            return sorted(out, key=lambda c: c.distance)
        m = np.array(moved)
        T = np.stack(poses)
        Ra, Rb = T[ii[m], :3, :3], T[jj[m], :3, :3]
        ta, tb = T[ii[m], :3, 3], T[jj[m], :3, 3]
        rel = np.empty((len(m), 3, 4))
        rel[:, :, :3] = np.einsum("kji,kjl->kil", Ra, Rb)  # R_aᵀ R_b
        rel[:, :, 3] = np.einsum("kji,kj->ki", Ra, tb - ta)  # R_aᵀ (t_b − t_a)
        same = np.zeros(len(m), dtype=bool)
        known = [records[k] for k in moved]
        has = np.array([r is not None for r in known])
        if has.any():
            old = np.stack([r.rel for r in known if r is not None])
            same[has] = np.abs(old - rel[has]).max(axis=(1, 2)) < 1e-12
        # results in the bodies' frames: carried over, or from one loop of exact queries
        dist = np.empty(len(m))
        exact = np.ones(len(m), dtype=bool)
        local_a, local_b, normal_a = np.empty((3, len(m), 3))
        for n in np.nonzero(same)[0].tolist():
            r = known[n]
            assert r is not None
            dist[n], local_a[n], local_b[n], normal_a[n] = (
                r.distance,
                r.local_a,
                r.local_b,
                r.normal_a,
            )
        fresh = np.nonzero(~same)[0]
        if len(fresh):
            lo, hi = aabbs if aabbs is not None else (None, None)
            oa, ob, kk, complete = object_pairs(
                layout, ii[m[fresh]], jj[m[fresh]], lo, hi, distance
            )
            d, pa, pb, normal = self.exact(layout.objects, oa, ob, kk, len(fresh))
            dist[fresh] = d
            exact[fresh] = complete | (d < distance)
            Raf, Rbf = Ra[fresh], Rb[fresh]
            local_a[fresh] = np.einsum("kji,kj->ki", Raf, pa - ta[fresh])  # R_aᵀ (p − t_a)
            local_b[fresh] = np.einsum("kji,kj->ki", Rbf, pb - tb[fresh])
            normal_a[fresh] = np.einsum("kji,kj->ki", Raf, normal)
        point_a = np.einsum("kij,kj->ki", Ra, local_a) + ta
        point_b = np.einsum("kij,kj->ki", Rb, local_b) + tb
        normal_w = np.einsum("kij,kj->ki", Ra, normal_a)
        for n, k in enumerate(moved):
            if not exact[n]:  # parts left out and none within: no exact result to keep
                self.records.pop(keys[k], None)
                continue
            carried = known[n] if same[n] else None
            record = _PairRecord(
                rel[n] if carried is None else carried.rel,  # no drift: the exact query's
                float(dist[n]),
                local_a[n],
                local_b[n],
                normal_a[n],
                point_a[n],
                point_b[n],
                normal_w[n],
                poses[il[k]],
                poses[jl[k]],
            )
            self.records[keys[k]] = record
            if record.distance < distance:
                out.append(record.result(keys[k]))
        return sorted(out, key=lambda c: c.distance)
