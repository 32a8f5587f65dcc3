"""A coal collision scene kept in sync with a model, and its exact queries."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import coal
import numpy as np

from .. import math as km
from ..errors import GeometryError, KineverseError
from ..kinematics import Mesh, RigidBody
from ..model import Handle, Model, Path, PathLike, find_instances
from ._meshes import MeshCache, MeshMode

__all__ = ["ClosestPoints", "CollisionScene", "Contact", "Subworld"]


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


@dataclass(eq=False)
class _Body:
    body: RigidBody
    pose: Any  # T_world_body, an expression or a constant array
    objects: list[tuple[Any, np.ndarray]] = field(default_factory=list)  # (coal object, T)
    symbols: frozenset[km.Symbol] = frozenset()
    T_world_body: np.ndarray = field(default_factory=lambda: np.eye(4))


def _set_pose(obj: Any, t: np.ndarray) -> None:
    obj.setRotation(np.ascontiguousarray(t[:3, :3]))
    obj.setTranslation(np.ascontiguousarray(t[:3, 3]))
    obj.computeAABB()


class Subworld:
    """The bodies whose pose depends on some symbols, with their poses in one compiled
    function; :meth:`update` evaluates it once and pushes every pose into coal."""

    def __init__(
        self, scene: CollisionScene, bodies: Sequence[Path], symbols: Sequence[km.Symbol]
    ) -> None:
        self.scene = scene
        self.bodies = tuple(bodies)
        self.symbols = tuple(symbols)
        self._entries = [scene._bodies[b] for b in self.bodies]
        self._objects = [obj for e in self._entries for obj, _ in e.objects]
        counts = [len(e.objects) for e in self._entries]
        self._first = np.concatenate([[0], np.cumsum(counts)]).astype(int).tolist()
        self._depends = np.array(
            [[sym in e.symbols for sym in self.symbols] for e in self._entries], dtype=bool
        ).reshape(len(self._entries), len(self.symbols))
        self._last: np.ndarray | None = None
        self._function = None
        if self._entries:
            placed = [e.pose @ t for e in self._entries for _, t in e.objects]
            # rotations and translations as separate stacks: each item is a contiguous
            # view, which coal takes without conversion
            self._function = km.compile(
                {
                    "T": [e.pose for e in self._entries],
                    "R": [km.as_expr(p)[:3, :3] for p in placed],
                    "p": [km.as_expr(p)[:3, 3] for p in placed],
                },
                self.symbols,
                backend=scene.backend,
            )

    def update(self, state: Mapping[km.Symbol, float] | Sequence[float] | np.ndarray) -> None:
        """Evaluate the poses for ``state`` (a mapping or a vector ordered like
        :attr:`symbols`) and move the coal objects."""
        if self._function is None:
            return
        if isinstance(state, Mapping):
            state = [state.get(s, 0.0) for s in self.symbols]
        values = np.asarray(state, dtype=float)
        out = self._function(values)
        T, R, p = out["T"], out["R"], out["p"]
        moving = None if self._last is None else self._depends[:, values != self._last].any(1)
        self._last = values.copy()
        if moving is None or moving.all():
            for entry, t in zip(self._entries, T, strict=True):
                entry.T_world_body = t
            for obj, r, t in zip(self._objects, R, p, strict=True):
                obj.setRotation(r)
                obj.setTranslation(t)
                obj.computeAABB()
            return
        # only bodies depending on a changed value: the others keep their pose
        for e in np.nonzero(moving)[0].tolist():
            self._entries[e].T_world_body = T[e]
            for o in range(self._first[e], self._first[e + 1]):
                obj = self._objects[o]
                obj.setRotation(R[o])
                obj.setTranslation(p[o])
                obj.computeAABB()


class CollisionScene:
    """Every rigid body with collision geometry below ``root`` as coal objects.

    The scene follows the model through its events: after ``model.dispatch_events()``
    added, changed and removed bodies are reflected. Mesh geometry per body: ``mesh_modes``
    maps path prefixes to ``"hull"`` or ``"bvh"``; by default bodies with a mass (robot
    links) get convex hulls and bodies without (environment, furniture) triangle BVHs.
    ``exclude`` lists body pairs never reported; kinematic parent–child pairs are skipped
    too. Bodies whose geometry cannot be built are left out and listed in :attr:`errors`.
    Poses are compiled with ``backend`` (C by default, cached on disk).
    """

    def __init__(
        self,
        model: Model,
        root: PathLike = "",
        *,
        mesh_modes: Mapping[PathLike, MeshMode] | None = None,
        exclude: Iterable[tuple[PathLike, PathLike]] = (),
        cache: MeshCache | None = None,
        on_error: Literal["raise", "warn"] = "raise",
        backend: Literal["casadi", "c"] = "c",
    ) -> None:
        self.model = model
        self.root = Path(root)
        self.cache = cache if cache is not None else MeshCache()
        self.mesh_modes = {Path(k): v for k, v in (mesh_modes or {}).items()}
        self.exclude = {frozenset((Path(a), Path(b))) for a, b in exclude}
        self.errors: dict[Path, str] = {}
        self._bodies: dict[Path, _Body] = {}
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._all: Subworld | None = None
        self._result = coal.DistanceResult()
        self._pairs: dict[tuple[Path, Path], _PairRecord] = {}
        self._layout: _Index | None = None
        self._state: dict[km.Symbol, float] = {}
        self.backend = backend
        self.sync(on_error=on_error)
        self._handle: Handle = model.on_path(self.root, lambda _changed: self.sync(on_error="warn"))

    # -- synchronisation --------------------------------------------------------------------------
    def mode(self, path: Path, body: RigidBody) -> MeshMode:
        best: tuple[int, MeshMode] | None = None
        for prefix, mode in self.mesh_modes.items():
            if prefix.is_prefix_of(path) and (best is None or len(prefix) > best[0]):
                best = (len(prefix), mode)
        if best is not None:
            return best[1]
        return "hull" if body.inertial is not None and body.inertial.mass > 0 else "bvh"

    def sync(self, *, on_error: Literal["raise", "warn"] = "raise") -> None:
        """Bring the scene up to date with the model (the event callback calls this)."""
        current = dict(find_instances(self.model.get(self.root), self.root, RigidBody))
        current = {p: b for p, b in current.items() if b.collisions}
        for path in [p for p in self._bodies if p not in current]:
            del self._bodies[path]
            self.errors.pop(path, None)
        failed: dict[Path, str] = {}
        for path, body in current.items():
            known = self._bodies.get(path)
            if known is not None and known.body is body:
                continue
            try:
                self._bodies[path] = self._build(path, body, known)
                self.errors.pop(path, None)
            except GeometryError as exc:
                failed[path] = str(exc)
                self._bodies.pop(path, None)
        self.errors.update(failed)
        self._all = None
        self._layout = None
        self._pairs = {k: v for k, v in self._pairs.items() if k[0] in current and k[1] in current}
        self.update(self._state)  # a model change keeps the configuration
        if failed:
            message = "; ".join(f"{p}: {m}" for p, m in failed.items())
            if on_error == "raise":
                raise GeometryError(f"bodies left out of the collision scene: {message}")
            warnings.warn(
                f"bodies left out of the collision scene: {message}", RuntimeWarning, stacklevel=2
            )

    def _build(self, path: Path, body: RigidBody, known: _Body | None) -> _Body:
        if known is not None and known.body.collisions is body.collisions:
            objects = known.objects  # only the pose changed
        else:
            mode = self.mode(path, body)
            objects = []
            for shape in body.collisions:
                try:
                    geometry = self.cache.geometry(shape.geometry, mode)
                except GeometryError as exc:
                    where = (
                        f" (file {shape.geometry.uri or shape.geometry.filename})"
                        if isinstance(shape.geometry, Mesh)
                        else ""
                    )
                    raise GeometryError(f"body {path}{where}: {exc}") from exc
                objects.append((coal.CollisionObject(geometry), np.asarray(shape.T_link_shape)))
        pose = body.pose
        symbols = km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()
        entry = _Body(body, pose, objects, symbols)
        if not symbols:
            entry.T_world_body = (
                km.as_expr(pose).to_numpy()
                if km.is_symbolic(pose)
                else np.asarray(pose, dtype=float)
            )
            for obj, t_shape in objects:
                _set_pose(obj, entry.T_world_body @ t_shape)
        return entry

    def close(self) -> None:
        """Stop following the model."""
        self._handle.remove()

    # -- poses ----------------------------------------------------------------------------------
    @property
    def bodies(self) -> tuple[Path, ...]:
        return tuple(self._bodies)

    @property
    def symbols(self) -> tuple[km.Symbol, ...]:
        """Every symbol a body pose depends on, by name (the order of :meth:`update`)."""
        found: set[km.Symbol] = set()
        for entry in self._bodies.values():
            found |= entry.symbols
        return tuple(sorted(found, key=lambda s: s.name))

    def subworld(self, symbols: Iterable[km.Symbol], *, include_static: bool = False) -> Subworld:
        """The bodies moving with ``symbols`` (plus the static ones if asked)."""
        wanted = frozenset(symbols)
        bodies = [
            p
            for p, e in self._bodies.items()
            if e.symbols & wanted or (include_static and not e.symbols)
        ]
        used = set().union(*(self._bodies[p].symbols for p in bodies)) if bodies else set()
        return Subworld(self, bodies, sorted(used, key=lambda s: s.name))

    def update(self, state: Mapping[km.Symbol, float] | Sequence[float] | np.ndarray) -> None:
        """Move every body to ``state`` (a mapping, missing symbols at 0, or a vector ordered
        like :attr:`symbols`)."""
        if self._all is None:
            moving = [p for p, e in self._bodies.items() if e.symbols]
            self._all = Subworld(self, moving, self.symbols)
        if not isinstance(state, Mapping):
            values = np.asarray(state, dtype=float).tolist()
            state = dict(zip(self._all.symbols, values, strict=True))
        self._state = dict(state)
        self._all.update(self._state)

    def pose(self, body: PathLike) -> np.ndarray:
        """The current T_world_body."""
        return self._entry(body).T_world_body

    def pose_expression(self, body: PathLike) -> Any:
        """T_world_body as the model's expression (to build symbolic contact expressions)."""
        return self._entry(body).pose

    def point_expression(self, body: PathLike, local: Sequence[float]) -> Any:
        """A point fixed on ``body`` (in body coordinates) as an expression of its pose."""
        return self.pose_expression(body) @ km.point3(*local[:3])

    def _entry(self, body: PathLike) -> _Body:
        path = Path(body)
        try:
            return self._bodies[path]
        except KeyError:
            raise KineverseError(
                f"{path} is not in the collision scene"
                + (f": {self.errors[path]}" if path in self.errors else " (no collision geometry?)")
            ) from None

    # -- queries --------------------------------------------------------------------------------
    def _closest(self, a: Path, b: Path, ea: _Body, eb: _Body) -> ClosestPoints:
        ds, pas, pbs, normals = self._exact_many([(ea, eb)])
        d, pa, pb, normal = ds[0], pas[0], pbs[0], normals[0]
        ta, tb = ea.T_world_body, eb.T_world_body  # rigid: the inverse is Rᵀ(p − t)
        return ClosestPoints(
            a,
            b,
            float(d),
            pa,
            pb,
            normal,
            (pa - ta[:3, 3]) @ ta[:3, :3],
            (pb - tb[:3, 3]) @ tb[:3, :3],
        )

    def closest_points(self, a: PathLike, b: PathLike) -> ClosestPoints:
        """The closest points of bodies ``a`` and ``b`` (over all their shapes)."""
        return self._closest(Path(a), Path(b), self._entry(a), self._entry(b))

    def _index(self) -> _Index:
        if self._layout is None:
            paths = list(self._bodies)
            where = {p: i for i, p in enumerate(paths)}
            skip = np.eye(len(paths), dtype=bool)
            for i, p in enumerate(paths):
                parent = self._bodies[p].body.parent
                if parent in where:  # kinematic parent and child touch by construction
                    skip[i, where[parent]] = skip[where[parent], i] = True
            for pair in self.exclude:
                members = tuple(pair)  # one member if a body was excluded with itself
                a, b = members[0], members[-1]
                if a in where and b in where:
                    skip[where[a], where[b]] = skip[where[b], where[a]] = True
            objects = [o for p in paths for o, _ in self._bodies[p].objects]
            counts = [len(self._bodies[p].objects) for p in paths]
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
            self._layout = _Index(paths, where, skip, objects, starts)
        return self._layout

    def closest_to(self, body: PathLike, within: float) -> list[ClosestPoints]:
        """Every other body closer than ``within`` to ``body``, nearest first."""
        index = self._index()
        i = index.where.get(Path(body))
        if i is None:
            self._entry(body)  # raises, naming the reason
        assert i is not None
        near = self._near(within)[i]
        others = np.nonzero(near)[0]
        return self._query(np.full(len(others), i), others, within)

    def _near(self, distance: float) -> np.ndarray:
        """Pairs whose world AABBs are closer than ``distance`` and not skipped."""
        index = self._index()
        boxes = [o.getAABB() for o in index.objects]
        lo_obj = np.array([bx.min_ for bx in boxes])
        hi_obj = np.array([bx.max_ for bx in boxes])
        lo = np.minimum.reduceat(lo_obj, index.starts)  # per body, over its shapes
        hi = np.maximum.reduceat(hi_obj, index.starts)
        gap = np.maximum(lo[:, None, :] - hi[None, :, :], lo[None, :, :] - hi[:, None, :])
        return np.all(gap < distance, axis=2) & ~index.skip

    def _query(self, ii: np.ndarray, jj: np.ndarray, distance: float) -> list[ClosestPoints]:
        """The closest points of the body pairs (ii[k], jj[k]) closer than ``distance``.

        A pair whose bodies did not move since its last query returns that result; a pair
        whose relative pose is unchanged (to 1e-12) carries it along with the bodies
        (distance, witness points and normal are invariant in the bodies' frames under a
        common rigid motion); every other pair gets an exact query. The exact queries run
        in one tight loop, the frame changes for all pairs at once in numpy.
        """
        if len(ii) == 0:
            return []
        index = self._index()
        entries = [self._bodies[p] for p in index.paths]
        poses = [e.T_world_body for e in entries]
        il, jl = ii.tolist(), jj.tolist()
        keys = [(index.paths[i], index.paths[j]) for i, j in zip(il, jl, strict=True)]
        records = [self._pairs.get(k) for k in keys]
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
            pairs = [(entries[il[moved[n]]], entries[jl[moved[n]]]) for n in fresh.tolist()]
            d, pa, pb, normal = self._exact_many(pairs)
            dist[fresh] = d
            Raf, Rbf = Ra[fresh], Rb[fresh]
            local_a[fresh] = np.einsum("kji,kj->ki", Raf, pa - ta[fresh])  # R_aᵀ (p − t_a)
            local_b[fresh] = np.einsum("kji,kj->ki", Rbf, pb - tb[fresh])
            normal_a[fresh] = np.einsum("kji,kj->ki", Raf, normal)
        point_a = np.einsum("kij,kj->ki", Ra, local_a) + ta
        point_b = np.einsum("kij,kj->ki", Rb, local_b) + tb
        normal_w = np.einsum("kij,kj->ki", Ra, normal_a)
        for n, k in enumerate(moved):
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
            self._pairs[keys[k]] = record
            if record.distance < distance:
                out.append(record.result(keys[k]))
        return sorted(out, key=lambda c: c.distance)

    def _exact_many(
        self, pairs: list[tuple[_Body, _Body]]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact distances of many body pairs in one loop: distances, world witness points
        on a and on b, unit normals from b to a."""
        d = np.full(len(pairs), np.inf)
        pa, pb, normal = np.zeros((3, len(pairs), 3))
        res, request, distance = self._result, self._request, coal.distance
        for k, (ea, eb) in enumerate(pairs):
            for oa, _ in ea.objects:
                for ob, _ in eb.objects:
                    res.clear()
                    dk = distance(oa, ob, request, res)
                    if dk < d[k]:
                        d[k] = dk
                        pa[k] = res.getNearestPoint1()
                        pb[k] = res.getNearestPoint2()
                        normal[k] = res.normal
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

    def contacts(self, a: PathLike, b: PathLike, *, max_contacts: int = 4) -> list[Contact]:
        """The contacts of two penetrating bodies (empty if they do not touch)."""
        pa, pb = Path(a), Path(b)
        request = coal.CollisionRequest()
        request.num_max_contacts = max_contacts
        request.enable_contact = True
        out = []
        for oa, _ in self._entry(pa).objects:
            for ob, _ in self._entry(pb).objects:
                result = coal.CollisionResult()
                if coal.collide(oa, ob, request, result):
                    for c in result.getContacts():
                        normal = -np.array(c.normal, dtype=float)
                        out.append(
                            Contact(
                                pa,
                                pb,
                                abs(float(c.penetration_depth)),
                                np.array(c.pos, dtype=float),
                                normal,
                            )
                        )
        return out

    def _bounds(self, bodies: Sequence[Path]) -> tuple[np.ndarray, np.ndarray]:
        boxes = [o.getAABB() for b in bodies for o, _ in self._bodies[b].objects]
        return (
            np.min([bx.min_ for bx in boxes], axis=0),
            np.max([bx.max_ for bx in boxes], axis=0),
        )

    def pairs_within(
        self, distance: float, *, between: tuple[PathLike, PathLike] | None = None
    ) -> list[ClosestPoints]:
        """All body pairs closer than ``distance``, nearest first.

        ``between=(prefix_a, prefix_b)`` keeps only pairs with one body below each prefix
        (``("pr2", "kitchen")``: robot–environment; ``("pr2", "pr2")``: self-distances).
        Candidates come from an axis-aligned box test over coal's world AABBs (vectorised;
        the Python bindings of coal 3 expose no usable broadphase callback), then every
        candidate gets an exact distance query — except pairs whose relative pose did not
        change since their last query (e.g. furniture while only the robot moves), which
        reuse it.
        """
        return self._query(*self._candidates(distance, between), distance)

    def _candidates(
        self, distance: float, between: tuple[PathLike, PathLike] | None
    ) -> tuple[np.ndarray, np.ndarray]:
        index = self._index()
        if len(index.paths) < 2:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        near = self._near(distance)
        if between is not None:
            ga, gb = (np.array([Path(g).is_prefix_of(p) for p in index.paths]) for g in between)
            near &= (ga[:, None] & gb[None, :]) | (gb[:, None] & ga[None, :])
        ii, jj = np.nonzero(np.triu(near, k=1))
        return ii, jj

    def candidates(
        self, distance: float, *, between: tuple[PathLike, PathLike] | None = None
    ) -> list[tuple[Path, Path]]:
        """The broadphase's answer: body pairs whose world AABBs are closer than
        ``distance`` (kinematic parent–child and excluded pairs left out)."""
        paths = self._index().paths
        ii, jj = self._candidates(distance, between)
        return [(paths[i], paths[j]) for i, j in zip(ii.tolist(), jj.tolist(), strict=True)]

    def objects(self, body: PathLike) -> list[Any]:
        """The coal ``CollisionObject`` of each collision shape of ``body``, placed at
        the current configuration (for queries of your own; do not move them)."""
        return [obj for obj, _ in self._entry(body).objects]


@dataclass(frozen=True)
class _Index:
    """The scene's bodies in a fixed order, and the pairs never queried (itself, the
    kinematic parent, user exclusions)."""

    paths: list[Path]
    where: dict[Path, int]
    skip: np.ndarray
    objects: list[Any]  # every coal object, body by body
    starts: np.ndarray  # index of each body's first object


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
