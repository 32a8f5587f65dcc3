"""What one frame's node in the viser scene carries: its handles, its visual meshes (GLB)
and collision shapes (plain triangles, made on first use), and when two versions of a
frame draw the same."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..kinematics import Frame, RigidBody, Shape
from ..model import Path

if TYPE_CHECKING:
    from ._scene import BodyNodes

__all__ = ["Node", "add_axes", "add_collisions", "add_visuals", "same_geometry", "wxyz_position"]

COLLISION_RGB = (255, 120, 20)


@dataclass
class Node:
    """A frame's node: ``name`` in the viser scene, below the node of ``parent``."""

    frame: Frame
    parent: Path | None
    name: str
    root: Any
    axes: Any = None  # made on first use
    visuals: list[Any] | None = None  # None: not added yet
    collisions: list[Any] | None = None  # made on first use


def add_axes(nodes: BodyNodes, node: Node) -> Any:
    """The node's axes (x red, y green, z blue), added to the scene once."""
    if node.axes is None:
        length = nodes.axes_length
        node.axes = nodes.server.scene.add_frame(
            f"{node.name}/~axes",
            show_axes=True,
            axes_length=length,
            axes_radius=length / 25,
            origin_radius=length / 12,
            visible=nodes.show_frames,
        )
    return node.axes


def add_visuals(nodes: BodyNodes, node: Node) -> list[Any]:
    """The node's visual meshes, added to the scene once."""
    if node.visuals is None:
        node.visuals = []
        shapes = node.frame.visuals if isinstance(node.frame, RigidBody) else ()
        for i, shape in enumerate(shapes):
            glb = nodes.assets.glb(shape.geometry)
            if glb is not None:
                wxyz, position = shape_pose(shape)
                node.visuals.append(
                    nodes.server.scene.add_glb(
                        f"{node.name}/~visual_{i}",
                        glb,
                        wxyz=wxyz,
                        position=position,
                        visible=nodes.show_visuals,
                        cast_shadow=nodes.shadows,
                        receive_shadow=nodes.shadows,
                    )
                )
    return node.visuals


def add_collisions(nodes: BodyNodes, node: Node) -> list[Any]:
    """The node's collision shapes (translucent orange), added to the scene once."""
    if node.collisions is None:
        node.collisions = []
        shapes = node.frame.collisions if isinstance(node.frame, RigidBody) else ()
        for i, shape in enumerate(shapes):
            triangles = nodes.assets.triangles(shape.geometry)
            if triangles is not None:
                wxyz, position = shape_pose(shape)
                node.collisions.append(
                    nodes.server.scene.add_mesh_simple(
                        f"{node.name}/~collision_{i}",
                        *triangles,
                        color=COLLISION_RGB,
                        opacity=0.5,
                        wxyz=wxyz,
                        position=position,
                        visible=nodes.show_collisions,
                        cast_shadow=False,
                        receive_shadow=False,
                    )
                )
    return node.collisions


def same_geometry(a: Frame, b: Frame) -> bool:
    """Same shapes (they are immutable and shared between versions of a body)."""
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


def wxyz_position(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions (w, x, y, z) and positions of (n, 4, 4) rigid transforms."""
    import viser.transforms as vtf

    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    return vtf.SO3.from_matrix(T[:, :3, :3]).wxyz, T[:, :3, 3]


def shape_pose(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """(wxyz, position) of a shape in its link."""
    wxyz, position = wxyz_position(np.asarray(shape.T_link_shape, dtype=float))
    return wxyz[0], position[0]
