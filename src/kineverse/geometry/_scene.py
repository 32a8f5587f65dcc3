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
    depth); ``normal`` is the unit vector from body b to body a; points are in the world
    frame, ``local_a``/``local_b`` in the bodies' own frames."""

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
        out = self._function(np.asarray(state, dtype=float))
        for entry, t in zip(self._entries, out["T"], strict=True):
            entry.T_world_body = t
        for obj, r, p in zip(self._objects, out["R"], out["p"], strict=True):
            obj.setRotation(r)
            obj.setTranslation(p)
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
        self._pairs: dict[tuple[Path, Path], tuple[np.ndarray, np.ndarray, ClosestPoints]] = {}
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
        best = None
        for oa, _ in ea.objects:
            for ob, _ in eb.objects:
                res = coal.DistanceResult()
                d = coal.distance(oa, ob, self._request, res)
                if best is None or d < best[0]:
                    best = (
                        d,
                        res.getNearestPoint1().copy(),
                        res.getNearestPoint2().copy(),
                        np.array(res.normal, dtype=float),
                    )
        assert best is not None
        d, pa, pb, n = best
        normal = -n  # coal's normal points from the first object to the second
        length = np.linalg.norm(normal)
        if length > 0:
            normal = normal / length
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

    def _skipped(self, a: Path, b: Path) -> bool:
        if a == b or frozenset((a, b)) in self.exclude:
            return True
        pa, pb = self._bodies[a].body.parent, self._bodies[b].body.parent
        return pa == b or pb == a

    def closest_to(self, body: PathLike, within: float) -> list[ClosestPoints]:
        """Every other body closer than ``within`` to ``body``, nearest first."""
        a = Path(body)
        ea = self._entry(a)
        lo, hi = self._bounds([a])
        out = []
        for b, eb in self._bodies.items():
            if self._skipped(a, b):
                continue
            blo, bhi = self._bounds([b])
            if np.any(blo - hi > within) or np.any(lo - bhi > within):
                continue
            cp = self._closest(a, b, ea, eb)
            if cp.distance < within:
                out.append(cp)
        return sorted(out, key=lambda c: c.distance)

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
        candidate gets an exact distance query; pairs whose bodies did not move since the
        last call reuse their result.
        """
        paths = list(self._bodies)
        if len(paths) < 2:
            return []
        lo = np.empty((len(paths), 3))
        hi = np.empty((len(paths), 3))
        for i, p in enumerate(paths):
            lo[i], hi[i] = self._bounds([p])
        gap = np.maximum(lo[:, None, :] - hi[None, :, :], lo[None, :, :] - hi[:, None, :])
        near = np.all(gap < distance, axis=2)
        if between is not None:
            ga, gb = (np.array([Path(g).is_prefix_of(p) for p in paths]) for g in between)
            near &= (ga[:, None] & gb[None, :]) | (gb[:, None] & ga[None, :])
        ii, jj = np.nonzero(np.triu(near, k=1))
        out = []
        cache: dict[tuple[Path, Path], tuple[np.ndarray, np.ndarray, ClosestPoints]] = {}
        for i, j in zip(ii.tolist(), jj.tolist(), strict=True):
            a, b = paths[i], paths[j]
            if self._skipped(a, b):
                continue
            ea, eb = self._bodies[a], self._bodies[b]
            known = self._pairs.get((a, b))
            if known is not None and known[0] is ea.T_world_body and known[1] is eb.T_world_body:
                cp = known[2]  # neither body moved since: reuse the exact result
            else:
                cp = self._closest(a, b, ea, eb)
            cache[(a, b)] = (ea.T_world_body, eb.T_world_body, cp)
            if cp.distance < distance:
                out.append(cp)
        self._pairs.update(cache)
        return sorted(out, key=lambda c: c.distance)
