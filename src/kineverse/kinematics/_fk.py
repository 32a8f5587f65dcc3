"""Forward kinematics of an articulated object, compiled into one function."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..model import Model, Path, PathLike
from ._types import ArticulatedObject

__all__ = ["ForwardKinematics"]


class ForwardKinematics:
    """The poses T_root_link of all (or some) links of an articulated object.

    The link poses in the model already share every tree prefix (each child's pose is its
    parent's pose times the joint transform), so the compiled function evaluates each
    common prefix once. Argument order (:attr:`symbols`): the joints' own DoF symbols in
    the object's joint order, then any other symbol the poses depend on (e.g. of a base
    joint connecting the object to the world), by name.
    """

    def __init__(
        self,
        model: Model,
        root: PathLike,
        *,
        links: Sequence[str] | None = None,
        backend: Literal["casadi", "c"] = "c",
    ) -> None:
        obj = model.get(root)
        if not isinstance(obj, ArticulatedObject):
            raise KineverseError(
                f"{root} holds a {type(obj).__name__}, not an articulated "
                "object (load a URDF there first)"
            )
        self.root = Path(root)
        self.links: tuple[str, ...] = tuple(links if links is not None else obj.links)
        unknown = [n for n in self.links if n not in obj.links]
        if unknown:
            raise KineverseError(f"{root} has no links {', '.join(unknown)}")
        poses = [obj.links[n].pose for n in self.links]
        ordered: list[km.Symbol] = []
        for joint in obj.joints.values():
            ordered.extend(s for s in joint.dofs() if s not in ordered)
        used: set[km.Symbol] = set()
        for pose in poses:
            if km.is_symbolic(pose):
                used |= km.free_symbols(pose)
        extra = sorted(used - set(ordered), key=lambda s: s.name)
        self.symbols: tuple[km.Symbol, ...] = (*ordered, *extra)
        self._joint_names = {j.name.rsplit("/", 1)[-1]: j for j in obj.joints.values()}
        self.function = km.compile(poses, self.symbols, backend=backend)

    def vector(self, values: Mapping[Any, float] | None = None) -> np.ndarray:
        """An argument vector from {joint name, joint path or symbol: value}; others 0."""
        q = np.zeros(len(self.symbols))
        index = {s: i for i, s in enumerate(self.symbols)}
        for key, value in (values or {}).items():
            sym = key if isinstance(key, km.Symbol) else self._symbol(str(key))
            if sym not in index:
                joint = self._joint_names.get(str(key))
                mimic = getattr(joint, "mimic", None)
                why = (
                    f" (it mimics {Path(mimic.joint).name}: set that one)"
                    if mimic is not None
                    else " (a joint without a DoF of its own)"
                    if joint is not None and not joint.dofs()
                    else ""
                )
                raise KineverseError(
                    f"{key!r} is not a DoF of {self.root}{why}; DoFs: {', '.join(self.dof_names())}"
                )
            q[index[sym]] = value
        return q

    def _symbol(self, key: str) -> km.Symbol:
        """A joint name (``elbow``), a multi-DoF joint's coordinate (``base/x``) or a path."""
        joint = self._joint_names.get(key)
        if joint is not None:
            return km.Position(joint.name)
        head, _, coordinate = key.rpartition("/")
        joint = self._joint_names.get(head)
        if joint is not None and coordinate:
            return km.Position(f"{joint.name}/{coordinate}")
        return km.Position(key)

    def dof_names(self) -> list[str]:
        """The DoFs as :meth:`vector` takes them: joint names, ``joint/x`` for the
        coordinates of multi-DoF joints, full paths for symbols of other objects."""
        prefix = f"{self.root}/joints/"
        return [s.dof[len(prefix) :] if s.dof.startswith(prefix) else s.dof for s in self.symbols]

    def __call__(self, q: Any) -> np.ndarray:
        """All poses for one configuration: an array (n_links, 4, 4)."""
        return self.function(q)

    def batch(self, qs: Any, *, out: np.ndarray | None = None) -> np.ndarray:
        """Poses for N configurations (rows of ``qs``): an array (N, n_links, 4, 4).

        ``out``: an (N, n_links · 16) float64 buffer to fill (see CompiledFunction.batch).
        """
        return self.function.batch(qs, out=out)

    def poses(self, q: Any) -> dict[str, np.ndarray]:
        """{link name: T_root_link} for one configuration."""
        return dict(zip(self.links, self.function(q), strict=True))
