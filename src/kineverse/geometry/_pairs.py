"""The incremental exact queries of many body pairs, with a bounding-volume branch and bound."""

from __future__ import annotations

from typing import Any, NamedTuple

import coal
import numpy as np

from ..model import Path
from ._results import PairArrays, Records

__all__ = ["Boxes", "Layout", "PairQueries", "object_pairs"]


class Layout(NamedTuple):
    """Bodies in a fixed order with their coal objects: body i owns the objects
    ``starts[i]:starts[i] + counts[i]`` of ``objects``."""

    paths: list[Path]
    objects: list[Any]
    starts: np.ndarray
    counts: np.ndarray


class Boxes(NamedTuple):
    """World bounding volumes of every coal object: the axis-aligned box (``centre`` ±
    ``half``) and the sphere around the object's local box (``centre``, ``radius``)."""

    centre: np.ndarray
    half: np.ndarray
    radius: np.ndarray


def object_pairs(
    layout: Layout, ii: np.ndarray, jj: np.ndarray, boxes: Boxes | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The object pairs (oa, ob) of the body pairs (ii[k], jj[k]), their k, and a lower
    bound of each object pair's distance from the bounding volumes (the larger of the
    boxes' and the spheres' distance; 0 without ``boxes``)."""
    ca, cb = layout.counts[ii], layout.counts[jj]
    sizes = ca * cb
    if int(sizes.max(initial=1)) == 1:  # one object per body: no expansion
        k = np.arange(len(ii))
        oa, ob = layout.starts[ii], layout.starts[jj]
    else:
        k = np.repeat(np.arange(len(ii)), sizes)
        r = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
        oa = layout.starts[ii][k] + r // cb[k]
        ob = layout.starts[jj][k] + r % cb[k]
    if boxes is None:
        return oa, ob, k, np.zeros(len(k))
    offset = boxes.centre[oa] - boxes.centre[ob]
    gap = np.maximum(np.abs(offset) - boxes.half[oa] - boxes.half[ob], 0.0)
    box = np.sqrt(np.einsum("ki,ki->k", gap, gap))
    sphere = np.sqrt(np.einsum("ki,ki->k", offset, offset)) - boxes.radius[oa] - boxes.radius[ob]
    return oa, ob, k, np.maximum(box, sphere)


class PairQueries:
    """Exact distances of body pairs, incremental over calls (see :meth:`query`).

    :attr:`calls` counts coal's distance calls of the last query (for benchmarks)."""

    def __init__(self) -> None:
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self.result = coal.DistanceResult()
        self.records = Records()
        self.calls = 0

    def keep(self, bodies: set[Path]) -> None:
        """Forget every pair with a body not in ``bodies`` (gone or rebuilt)."""
        self.records.keep(bodies)

    def exact(
        self,
        layout: Layout,
        ii: np.ndarray,
        jj: np.ndarray,
        boxes: Boxes | None = None,
        within: float = np.inf,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The smallest distance over the object pairs of each body pair (ii[k], jj[k]):
        distances, world witness points on a and on b, unit normals from b to a,
        ``exact[k]``: the distance is exact (else it is only known to be ≥ ``within``),
        and a lower bound of each distance (the distance where exact).

        Branch and bound: object pairs are taken in the order of their bounding volumes'
        lower bound; one whose (positive) bound is not below the pair's best distance so
        far, or not below ``within``, is not queried."""
        n = len(ii)
        oa, ob, k, bound = object_pairs(layout, ii, jj, boxes)
        res, request, distance, objects = self.result, self.request, coal.distance, layout.objects
        best = [np.inf] * n
        first: list[Any] = [None] * n  # witness points (coal's copies)
        second: list[Any] = [None] * n
        touching: list[Any] = [None] * n  # coal's normal where the points do not give one
        calls = 0
        near = np.nonzero(bound < within)[0]  # the others cannot be closer than within
        order = near[np.argsort(bound[near], kind="stable")]
        for a, b, kk, low in zip(
            oa[order].tolist(), ob[order].tolist(), k[order].tolist(), bound[order].tolist(),
            strict=True,
        ):  # fmt: skip
            if low >= best[kk] and low > 0:  # a bound of 0 does not bound a penetration
                continue
            res.clear()
            dk = distance(objects[a], objects[b], request, res)
            calls += 1
            if dk < best[kk]:
                best[kk] = dk
                first[kk] = res.getNearestPoint1()
                second[kk] = res.getNearestPoint2()
                touching[kk] = res.normal if -1e-6 < dk < 1e-6 else None
        self.calls += calls
        d = np.array(best)
        missing = np.zeros(3)
        pa = np.array([missing if p is None else p for p in first]).reshape(n, 3)
        pb = np.array([missing if p is None else p for p in second]).reshape(n, 3)
        skipped = bound >= within
        exact = (d < within) | (np.bincount(k[skipped], minlength=n) == 0)
        # not exact: the nearest of the queried and the skipped parts (k is sorted)
        starts = np.searchsorted(k, np.arange(n))
        lower = np.minimum(d, np.minimum.reduceat(np.where(skipped, bound, np.inf), starts))
        # the unit normal b → a: pa − pb when apart, pb − pa when penetrating (coal's
        # witness points are |d| apart); where they touch, coal's normal (which points from
        # the first object to the second, and which coal leaves unset for meshes)
        gap = (pa - pb) * np.where(d < 0, -1.0, 1.0)[:, None]
        length = np.sqrt(np.einsum("ki,ki->k", gap, gap))[:, None]
        normal = np.divide(gap, length, out=np.zeros_like(gap), where=length > 1e-12)
        for kk, coal_normal in enumerate(touching):
            if coal_normal is not None:
                given = -np.asarray(coal_normal, dtype=float)
                valid = abs(float(np.linalg.norm(given)) - 1.0) < 1e-6
                normal[kk] = given if valid else 0.0
        return d, pa, pb, normal, exact, lower

    def arrays(
        self,
        layout: Layout,
        T: np.ndarray,
        stamps: np.ndarray,
        ii: np.ndarray,
        jj: np.ndarray,
        distance: float,
        boxes: Boxes | None = None,
        reach: np.ndarray | None = None,
    ) -> PairArrays:
        """The pairs (ii[k], jj[k]) closer than ``distance``, nearest first, as arrays
        (``T[i]``: T_world_body of body i; ``stamps[i]`` changes whenever body i moves;
        ``records.closest_points(found.slot)``: as closest points).

        A pair whose bodies did not move since its last query returns that result; a pair
        whose relative pose is unchanged (to 1e-12) carries it along with the bodies
        (distance, witness points and normal are invariant in the bodies' frames under a
        common rigid motion); a pair last known to be farther than ``distance`` by more
        than its bodies moved relative to each other since stays out (``reach[j]``: the
        radius around body j's origin that holds its shapes; the relative motion moves
        b's points in a's frame by at most |Δt| + ‖ΔR‖·reach); every other pair gets an
        exact query (:meth:`exact`). The bookkeeping is vectorised over the pairs; only
        coal's calls loop in Python.
        """
        self.calls = 0
        records = self.records
        records.follow(layout.paths)
        if len(ii) == 0:
            return records.arrays(np.zeros(0, dtype=np.int64))
        slot, unmoved = records.find(ii, jj, stamps)
        if len(records.key):  # records of a lower bound only
            bound = (slot >= 0) & records.bound[np.maximum(slot, 0)]
            known = unmoved & (~bound | (records.dist[np.maximum(slot, 0)] >= distance))
        else:
            bound = known = np.zeros(len(ii), dtype=bool)
        kept = slot[known & ~bound]
        kept = kept[records.dist[kept] < distance]
        m = np.nonzero(~known)[0]
        if len(m):
            im, jm = ii[m], jj[m]
            Ra, Rb, ta, tb = T[im, :3, :3], T[jm, :3, :3], T[im, :3, 3], T[jm, :3, 3]
            rel = np.empty((len(m), 3, 4))
            rel[:, :, :3] = Ra.transpose(0, 2, 1) @ Rb  # R_aᵀ R_b
            rel[:, :, 3] = np.einsum("kji,kj->ki", Ra, tb - ta)  # R_aᵀ (t_b − t_a)
            if reach is not None and len(records.key):  # still out of reach: no query
                far = _out_of_reach(records, slot[m], rel, reach[jm], distance)
                if far.any():
                    m, im, jm, rel = m[~far], im[~far], jm[~far], rel[~far]
                    Ra, Rb, ta, tb = Ra[~far], Rb[~far], ta[~far], tb[~far]
            same = records.same(slot[m], rel) & ~bound[m]
            dist = np.empty(len(m))
            local = np.empty((len(m), 3, 3))  # local_a, local_b, normal in a's frame
            dist[same], local[same] = records.dist[slot[m][same]], records.local[slot[m][same]]
            exact = np.ones(len(m), dtype=bool)
            world = np.empty((len(m), 3, 3))  # point_a, point_b, normal
            f = np.nonzero(~same)[0]
            if len(f):
                d, pa, pb, normal, exact[f], lower = self.exact(
                    layout, im[f], jm[f], boxes, distance
                )
                dist[f] = np.where(exact[f], d, lower)
                local[f, 0] = np.einsum("kji,kj->ki", Ra[f], pa - ta[f])  # R_aᵀ (p − t_a)
                local[f, 1] = np.einsum("kji,kj->ki", Rb[f], pb - tb[f])
                local[f, 2] = np.einsum("kji,kj->ki", Ra[f], normal)
                world[f, 0], world[f, 1], world[f, 2] = pa, pb, normal
            c = np.nonzero(same)[0]
            if len(c):  # carried along: the bodies' frames to the world
                world[c, 0] = np.einsum("kij,kj->ki", Ra[c], local[c, 0]) + ta[c]
                world[c, 1] = np.einsum("kij,kj->ki", Rb[c], local[c, 1]) + tb[c]
                world[c, 2] = np.einsum("kij,kj->ki", Ra[c], local[c, 2])
            kept_keys = records.key[kept]  # slots change when records are added
            new = records.store(
                im, jm, slot[m], stamps, np.where(same[:, None, None], np.nan, rel), dist,
                local, world, exact, distance,
            )  # fmt: skip
            kept = np.searchsorted(records.key, np.concatenate([kept_keys, new]))
        order = np.argsort(records.dist[kept], kind="stable")
        return records.arrays(kept[order])


def _out_of_reach(
    records: Records, slots: np.ndarray, rel: np.ndarray, reach: np.ndarray, within: float
) -> np.ndarray:
    """Pairs whose record (a distance, or a lower bound of it, at the relative pose
    ``records.rel``) is farther than ``within`` by more than the relative motion since."""
    old = records.rel[np.maximum(slots, 0)]
    change = rel - old
    moved = np.sqrt(np.einsum("ki,ki->k", change[:, :, 3], change[:, :, 3]))
    moved += np.sqrt(np.einsum("kij,kij->k", change[:, :, :3], change[:, :, :3])) * reach
    out = (slots >= 0) & (records.dist[np.maximum(slots, 0)] - moved >= within)
    return out & ~np.isnan(moved)
