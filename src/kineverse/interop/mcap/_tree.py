"""The TF tree of a model: a ROS frame name per frame, each frame's parent in the tree,
and which relations move (published on ``/tf``) and which do not (``/tf_static``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...kinematics import FramePoses, frames_urdf
from ...model import Path

__all__ = ["FrameTree", "frame_names"]


def frame_names(paths: list[Path]) -> dict[Path, str]:
    """ROS frame names: the model path without its ``links`` parts (``pr2/base_link``)
    where that is unambiguous, the whole path otherwise."""
    short = {p: "/".join(part for part in p if part != "links") or str(p) for p in paths}
    counts: dict[str, int] = {}
    for name in short.values():
        counts[name] = counts.get(name, 0) + 1
    return {p: (n if counts[n] == 1 else str(p)) for p, n in short.items()}


class FrameTree:
    """The frames of :class:`FramePoses` as a TF tree under one root frame ``root``.

    A frame whose parent is among the frames hangs below it (T_parent_frame); the others
    hang below ``root`` with their pose. A root frame named ``world`` whose pose is the
    identity is the tree's root itself.
    """

    def __init__(self, poses: FramePoses) -> None:
        self.poses = poses
        paths = list(poses.frames)
        self.names = frame_names(paths)
        taken = set(self.names.values())
        world = [p for p in paths if self.names[p] == "world" and _is_root(poses, p)]
        self.root_path: Path | None = None
        if world and np.allclose(poses.static.get(world[0], np.zeros(4)), np.eye(4)):
            self.root_path = world[0]
            self.root = "world"
        else:
            self.root = "world" if "world" not in taken else "kineverse_world"
        #: (parent name, child name, T_parent_child) of the relations that never move.
        self.static: list[tuple[str, str, np.ndarray]] = []
        #: (parent name, child name, parent path or None, child path) of the others.
        self.moving: list[tuple[str, str, Path | None, Path]] = []
        for path, frame in poses.frames.items():
            if path == self.root_path:
                continue
            parent = frame.parent if frame.parent in poses.frames else None
            parent_name = self.names[parent] if parent is not None else self.root
            relative = frame.T_parent_frame if parent is not None else frame.pose
            if _moves(relative):
                self.moving.append((parent_name, self.names[path], parent, path))
            else:
                self.static.append((parent_name, self.names[path], _numeric(relative)))

    def relative_poses(self, values: Mapping[Any, float]) -> np.ndarray:
        """(len(moving), 4, 4) T_parent_child of the moving relations at ``values``."""
        if not self.moving:
            return np.zeros((0, 4, 4))
        world = self.poses(values)
        eye = np.eye(4)
        parents = np.stack([world[p] if p is not None else eye for _, _, p, _ in self.moving])
        children = np.stack([world[c] for _, _, _, c in self.moving])
        return np.linalg.inv(parents) @ children

    def urdf(self, name: str = "kineverse") -> str:
        """A URDF of the tree (see :func:`kineverse.kinematics.frames_urdf`)."""
        links: dict[str, Any] = {self.names[p]: f for p, f in self.poses.frames.items()}
        if self.root_path is None:
            from ...kinematics import Frame

            links = {self.root: Frame(), **links}
        joints: list[tuple[str, str, Any]] = [(p, c, T) for p, c, T in self.static]
        joints += [(p, c, None) for p, c, _, _ in self.moving]
        return frames_urdf(name, links, joints)


def _is_root(poses: FramePoses, path: Path) -> bool:
    return poses.frames[path].parent not in poses.frames


def _moves(transform: Any) -> bool:
    from ... import math as km

    return km.is_symbolic(transform) and bool(km.free_symbols(transform))


def _numeric(transform: Any) -> np.ndarray:
    from ... import math as km

    if km.is_symbolic(transform):
        return km.as_expr(transform).to_numpy().astype(float)
    return np.asarray(transform, dtype=float)
