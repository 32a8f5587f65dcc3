"""Connecting frames through joints, and kinematic queries on a model."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .. import math as km
from ..errors import OperationError
from ..model import (
    Create,
    InsertAfter,
    Model,
    Operation,
    Path,
    PathLike,
    find_instances,
    operation_type,
)
from ._joints import Joint
from ._types import Frame, RigidBody

__all__ = [
    "Connect",
    "bodies_moving_with",
    "frame_pose",
    "frame_symbols",
    "frames",
    "insert_joint",
]


@operation_type
@dataclass(frozen=True)
class Connect(Operation):
    """Attach frame ``child`` to frame ``parent`` through the joint stored at ``joint``.

    Reads the joint, the parent's pose and the child; writes the child with
    ``parent``, ``T_parent_frame`` = the joint's transform and ``pose`` = parent pose ·
    transform. Tag it ``connect <parent> <child>``.
    """

    joint: PathLike
    parent: PathLike
    child: PathLike

    def __post_init__(self) -> None:
        for name in ("joint", "parent", "child"):
            object.__setattr__(self, name, Path(getattr(self, name)))
        reads = (Path(self.joint), Path(self.parent) / "pose", Path(self.child))
        object.__setattr__(self, "_paths", (reads, (Path(self.child),)))

    def reads(self) -> tuple[Path, ...]:
        return self._paths[0]  # type: ignore[attr-defined]

    def writes(self) -> tuple[Path, ...]:
        return self._paths[1]  # type: ignore[attr-defined]

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        joint_path, pose_path, child_path = self.reads()
        joint, parent_pose, child = inputs[joint_path], inputs[pose_path], inputs[child_path]
        parent = self.parent
        if not isinstance(joint, Joint):
            raise OperationError(f"{self.joint} holds a {type(joint).__name__}, not a joint")
        if not isinstance(child, Frame):
            raise OperationError(f"{self.child} holds a {type(child).__name__}, not a frame")
        if (joint.parent, joint.child) != (parent, child_path):
            raise OperationError(
                f"joint {self.joint} connects {joint.parent} to {joint.child}, not "
                f"{self.parent} to {self.child}"
            )
        transform = joint.transform()
        return {
            child_path: _placed(
                child, parent=parent, T_parent_frame=transform, pose=parent_pose @ transform
            )
        }


def _placed(frame: Frame, **fields: Any) -> Frame:
    """``dataclasses.replace(frame, **fields)``, without its per-call field analysis for
    the frame types that have no ``__post_init__`` (URDF loading places every link)."""
    cls = type(frame)
    names = _FIELDS.get(cls)
    if names is None:
        every = dataclasses.fields(cls)
        plain = all(f.init for f in every) and not hasattr(cls, "__post_init__")
        names = _FIELDS[cls] = tuple(f.name for f in every) if plain else ()
    if not names or not hasattr(frame, "__dict__"):
        return dataclasses.replace(frame, **fields)
    new = object.__new__(cls)
    new.__dict__.update({n: fields[n] if n in fields else getattr(frame, n) for n in names})
    return new


_FIELDS: dict[type, tuple[str, ...]] = {}


def frames(model: Model, root: PathLike = "") -> dict[Path, Frame]:
    """Every frame (and rigid body) at or below ``root``."""
    return dict(find_instances(model.get(root), Path(root), Frame))


def frame_pose(model: Model, frame: PathLike, relative_to: PathLike | None = None) -> Any:
    """T_ref_frame: the pose of ``frame`` in frame ``relative_to`` (default: the root)."""
    pose = model.get(Path(frame) / "pose")
    if relative_to is None:
        return pose
    return km.inverse(model.get(Path(relative_to) / "pose")) @ pose


def frame_symbols(model: Model, frame: PathLike) -> frozenset[km.Symbol]:
    """The symbols the pose of ``frame`` depends on."""
    pose = model.get(Path(frame) / "pose")
    return km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()


def bodies_moving_with(
    model: Model, symbols: Iterable[km.Symbol], root: PathLike = ""
) -> list[Path]:
    """The rigid bodies at or below ``root`` whose pose depends on any of ``symbols``."""
    wanted = frozenset(symbols)
    return [
        path
        for path, body in find_instances(model.get(root), Path(root), RigidBody)
        if body.symbols & wanted
    ]


def insert_joint(model: Model, path: PathLike, joint: Joint, *, after: str) -> None:
    """Store ``joint`` at ``path`` and connect its child to its parent, right after the
    operation tagged ``after`` (tags ``create <path>`` and ``connect <parent> <child>``).

    The thesis' example: a loaded Fetch on a differential drive, inserted after
    ``create fetch/links/base_link`` so every later connect sees the moving base.
    """
    path = Path(path)
    create, connect = f"create {path}", f"connect {joint.parent} {joint.child}"
    model.change(
        [
            InsertAfter(after, create, Create(path, joint)),
            InsertAfter(create, connect, Connect(path, joint.parent, joint.child)),
        ]
    )
