"""A coal collision scene kept in sync with a model."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal

import coal
import numpy as np

from .. import math as km
from ..errors import GeometryError, KineverseError
from ..kinematics import COLLISION_RULES_SUFFIX as _RULES_SUFFIX
from ..kinematics import Mesh, RigidBody
from ..model import Handle, Model, Path, PathLike, find_instances
from ._meshes import MeshCache, MeshMode
from ._queries import SceneQueries
from ._subworld import Body, Subworld, set_pose

__all__ = ["CollisionScene"]


class CollisionScene(SceneQueries):
    """Every rigid body with collision geometry below ``root`` as coal objects.

    The scene follows the model through its events: after ``model.dispatch_events()``
    added, changed and removed bodies (and changed collision rules) are reflected. Mesh
    geometry per body: ``mesh_modes`` maps path prefixes to a :data:`MeshMode` (``"hull"``,
    ``"bvh"``, ``"decomposition"`` or ``"auto"``); by default bodies with a mass (robot
    links) get convex hulls and bodies without (environment, furniture) triangle BVHs.
    Pairs never checked: kinematic parent–child pairs, ``exclude``, and the collision
    rules (the defaults and the model's, see :meth:`rules_skip`) unless a query is asked
    to ignore them. Bodies whose geometry cannot be built are left out and listed in
    :attr:`errors`. Poses are compiled with ``backend`` (C by default, cached on disk).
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
        super().__init__()
        self.model = model
        self.root = Path(root)
        self.cache = cache if cache is not None else MeshCache()
        self.mesh_modes = {Path(k): v for k, v in (mesh_modes or {}).items()}
        self.exclude = {frozenset((Path(a), Path(b))) for a, b in exclude}
        self.errors: dict[Path, str] = {}
        self._bodies: dict[Path, Body] = {}
        self._all: Subworld | None = None
        self._state: dict[km.Symbol, float] = {}
        self.backend = backend
        self.sync(on_error=on_error)
        self._handles: list[Handle] = [
            model.on_path(self.root, lambda _changed: self.sync(on_error="warn"))
        ]
        if self.root:  # rules live beside their object, maybe outside the root
            self._handles.append(model.on_path("", self._rules_changed))

    def _rules_changed(self, changed: frozenset[Path]) -> None:
        if any(p and p[-1].endswith(_RULES_SUFFIX) for p in changed):
            self._layout = None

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
        unchanged = set()
        for path, body in current.items():
            known = self._bodies.get(path)
            if known is not None and known.body is body:
                unchanged.add(path)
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
        self._queries.keep(unchanged)  # a rebuilt body's old results are wrong
        self.update(self._state)  # a model change keeps the configuration
        if failed:
            message = "; ".join(f"{p}: {m}" for p, m in failed.items())
            if on_error == "raise":
                raise GeometryError(f"bodies left out of the collision scene: {message}")
            warnings.warn(
                f"bodies left out of the collision scene: {message}", RuntimeWarning, stacklevel=2
            )

    def _build(self, path: Path, body: RigidBody, known: Body | None) -> Body:
        if known is not None and known.body.collisions is body.collisions:
            objects = known.objects  # only the pose changed
        else:
            mode = self.mode(path, body)
            objects = []
            for shape in body.collisions:
                try:
                    geometries = self.cache.geometries(shape.geometry, mode)
                except GeometryError as exc:
                    where = (
                        f" (file {shape.geometry.uri or shape.geometry.filename})"
                        if isinstance(shape.geometry, Mesh)
                        else ""
                    )
                    raise GeometryError(f"body {path}{where}: {exc}") from exc
                t_shape = np.asarray(shape.T_link_shape)
                objects.extend((coal.CollisionObject(g), t_shape) for g in geometries)
        pose = body.pose
        symbols = km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()
        entry = Body(body, pose, objects, symbols)
        if not symbols:
            entry.T_world_body = (
                km.as_expr(pose).to_numpy()
                if km.is_symbolic(pose)
                else np.asarray(pose, dtype=float)
            )
            for obj, t_shape in objects:
                set_pose(obj, entry.T_world_body @ t_shape)
        return entry

    def close(self) -> None:
        """Stop following the model."""
        for handle in self._handles:
            handle.remove()
        self._handles = []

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

    def vertices(self, body: PathLike) -> np.ndarray:
        """The vertices of the body's convex shapes (hulls, convex parts, box corners) in
        the body's frame, (n, 3); none of triangle BVHs and curved primitives."""
        out = [np.zeros((0, 3))]
        for obj, t_shape in self._entry(body).objects:
            geometry = obj.collisionGeometry()
            if isinstance(geometry, coal.ConvexBase):
                points = np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
            elif isinstance(geometry, coal.Box):
                signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
                points = signs * np.asarray(geometry.halfSide, dtype=float)
            else:
                continue
            out.append(points @ t_shape[:3, :3].T + t_shape[:3, 3])
        return np.concatenate(out)

    def _entry(self, body: PathLike) -> Body:
        path = Path(body)
        try:
            return self._bodies[path]
        except KeyError:
            raise KineverseError(
                f"{path} is not in the collision scene"
                + (f": {self.errors[path]}" if path in self.errors else " (no collision geometry?)")
            ) from None

    def _sample_poses(self, paths: Sequence[Path], samples: int = 4) -> np.ndarray:
        """World poses of ``paths`` at a few random configurations: (samples, n, 4, 4)."""
        if self._all is None:
            self.update(self._state)
        assert self._all is not None
        if not paths:
            return np.zeros((samples, 0, 4, 4))
        T = np.stack([self._bodies[p].T_world_body for p in paths])
        T = np.repeat(T[None], samples, axis=0)
        sub = self._all
        if sub.function is not None:
            states = np.random.default_rng(0).uniform(-1.5, 1.5, (samples, len(sub.symbols)))
            out = sub.function.batch(states).reshape(samples, -1, 3, 4)
            moving = sub.poses(out)
            where = {b: i for i, b in enumerate(sub.bodies)}
            for i, p in enumerate(paths):
                if p in where:
                    T[:, i] = moving[:, where[p]]
        return T
