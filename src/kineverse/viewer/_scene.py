"""The viser scene of a model's bodies: one node per frame carrying its visuals, its
collision shapes (drawn only when asked) and its axes; poses are set per frame."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..kinematics import Frame, RigidBody, Shape
from ..model import Path
from ._assets import AssetCache

__all__ = ["BodyNodes", "node_name"]

COLLISION_RGB = (255, 120, 20)


def node_name(path: Path) -> str:
    """The viser node of a frame: a flat name, so frames nested in paths stay independent."""
    return "/kv/" + str(path).replace("/", "|")


def _wxyz_position(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import viser.transforms as vtf

    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    return vtf.SO3.from_matrix(T[:, :3, :3]).wxyz, T[:, :3, 3]


@dataclass
class _Node:
    frame: Frame
    root: Any
    axes: Any
    visuals: list[Any]
    collisions: list[Any] | None = None  # made on first use
    pose: np.ndarray = field(default_factory=lambda: np.full((4, 4), np.nan))


class BodyNodes:
    """Nodes of the frames in a viser scene, kept in step with a model by :meth:`sync`."""

    def __init__(
        self, server: Any, assets: AssetCache | None = None, *, shadows: bool = False
    ) -> None:
        self.server = server
        self.shadows = shadows
        self.assets = assets if assets is not None else AssetCache()
        self.nodes: dict[Path, _Node] = {}
        self.show_visuals = True
        self.show_collisions = False
        self.show_frames = False
        self.axes_length = 0.1

    def sync(self, frames: Mapping[Path, Frame]) -> tuple[list[Path], list[Path]]:
        """Add the frames that are new or whose geometry changed, remove the ones gone.
        Returns (added, removed) paths."""
        removed = [
            p for p, n in self.nodes.items() if p not in frames or not _same(n.frame, frames[p])
        ]
        for path in removed:
            self._remove(path)
        added = [p for p in frames if p not in self.nodes]
        for path in added:
            self._add(path, frames[path])
        for path, frame in frames.items():
            self.nodes[path].frame = frame
        return added, [p for p in removed if p not in frames]

    def _add(self, path: Path, frame: Frame) -> None:
        scene = self.server.scene
        name = node_name(path)
        root = scene.add_frame(name, show_axes=False)
        axes = scene.add_frame(
            f"{name}/axes",
            show_axes=True,
            axes_length=self.axes_length,
            axes_radius=self.axes_length / 25,
            origin_radius=self.axes_length / 12,
            visible=self.show_frames,
        )
        visuals = []
        for i, shape in enumerate(frame.visuals if isinstance(frame, RigidBody) else ()):
            glb = self.assets.glb(shape.geometry)
            if glb is not None:
                wxyz, position = _shape_pose(shape)
                visuals.append(
                    scene.add_glb(
                        f"{name}/visual_{i}",
                        glb,
                        wxyz=wxyz,
                        position=position,
                        visible=self.show_visuals,
                        cast_shadow=self.shadows,
                        receive_shadow=self.shadows,
                    )
                )
        self.nodes[path] = _Node(frame, root, axes, visuals)
        if self.show_collisions:
            self._collisions(self.nodes[path], path)

    def _collisions(self, node: _Node, path: Path) -> list[Any]:
        if node.collisions is None:
            node.collisions = []
            shapes = node.frame.collisions if isinstance(node.frame, RigidBody) else ()
            for i, shape in enumerate(shapes):
                triangles = self.assets.triangles(shape.geometry)
                if triangles is not None:
                    wxyz, position = _shape_pose(shape)
                    node.collisions.append(
                        self.server.scene.add_mesh_simple(
                            f"{node_name(path)}/collision_{i}",
                            *triangles,
                            color=COLLISION_RGB,
                            opacity=0.5,
                            wxyz=wxyz,
                            position=position,
                            cast_shadow=False,
                            receive_shadow=False,
                        )
                    )
        return node.collisions

    def _remove(self, path: Path) -> None:
        node = self.nodes.pop(path)
        for handle in [*node.visuals, *(node.collisions or []), node.axes, node.root]:
            handle.remove()

    def clear(self) -> None:
        for path in list(self.nodes):
            self._remove(path)

    def set_poses(self, poses: Mapping[Path, np.ndarray], *, tolerance: float = 1e-9) -> int:
        """Move the frames to ``poses`` (T_world_frame); only frames that moved are sent.
        Returns the number of frames sent."""
        paths = [p for p in poses if p in self.nodes]
        if not paths:
            return 0
        new = np.stack([poses[p] for p in paths])
        old = np.stack([self.nodes[p].pose for p in paths])
        # NaN (never sent) compares as moved
        still = np.abs(new - old).reshape(len(paths), -1).max(axis=1) <= tolerance
        moved = [i for i in range(len(paths)) if not still[i]]
        if not moved:
            return 0
        wxyz, position = _wxyz_position(new[moved])
        for j, i in enumerate(moved):
            node = self.nodes[paths[i]]
            node.pose = new[i]
            node.root.wxyz = wxyz[j]
            node.root.position = position[j]
        return len(moved)

    def set_visibility(
        self,
        *,
        visuals: bool | None = None,
        collisions: bool | None = None,
        frames: bool | None = None,
    ) -> None:
        """Show or hide the visual meshes, the collision shapes and the frames' axes."""
        if visuals is not None:
            self.show_visuals = visuals
        if collisions is not None:
            self.show_collisions = collisions
        if frames is not None:
            self.show_frames = frames
        for path, node in self.nodes.items():
            for handle in node.visuals:
                handle.visible = self.show_visuals
            if self.show_collisions or node.collisions:
                for handle in self._collisions(node, path):
                    handle.visible = self.show_collisions
            node.axes.visible = self.show_frames

    def frame_camera(self) -> bool:
        """Point the camera (new and connected clients) at the frames; False if none."""
        bounds = self.bounds()
        if bounds is None:
            return False
        lo, hi = bounds
        centre = (lo + hi) / 2
        size = max(float(np.max(hi - lo)), 1.0)
        eye = tuple(centre + np.array([0.7, -1.0, 0.6]) * size)
        cameras = [self.server.initial_camera]
        cameras += [c.camera for c in self.server.get_clients().values()]
        for camera in cameras:
            camera.look_at = tuple(centre)
            camera.position = eye
        return True

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Lower and upper corner of the frames' origins (None without frames)."""
        points = [n.pose[:3, 3] for n in self.nodes.values() if np.isfinite(n.pose).all()]
        if not points:
            return None
        return np.min(points, axis=0), np.max(points, axis=0)


def _same(a: Frame, b: Frame) -> bool:
    """Same geometry (the shapes are immutable and shared between versions of a body)."""
    if a is b:
        return True
    if isinstance(a, RigidBody) != isinstance(b, RigidBody):
        return False
    if not isinstance(a, RigidBody) or not isinstance(b, RigidBody):
        return True
    return _shapes_same(a.visuals, b.visuals) and _shapes_same(a.collisions, b.collisions)


def _shapes_same(a: tuple[Shape, ...], b: tuple[Shape, ...]) -> bool:
    return len(a) == len(b) and all(
        x is y or (x.geometry == y.geometry and np.array_equal(x.T_link_shape, y.T_link_shape))
        for x, y in zip(a, b, strict=True)
    )


def _shape_pose(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    wxyz, position = _wxyz_position(np.asarray(shape.T_link_shape, dtype=float))
    return wxyz[0], position[0]
