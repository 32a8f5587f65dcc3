"""What one frame's node in the viser scene carries: its handles, its visual meshes (GLB;
a rigid group's in one document on the group's root) and collision shapes (plain
triangles, made on first use), and when two versions of a frame draw the same."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..kinematics import Frame, RigidBody, Shape
from ..model import Path

if TYPE_CHECKING:
    from ._scene import BodyNodes

__all__ = [
    "Node",
    "add_axes",
    "add_collisions",
    "add_visuals",
    "inverse",
    "relative_poses",
    "same_geometry",
    "wxyz_position",
]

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


def add_visuals(
    nodes: BodyNodes, node: Node, frames: list[tuple[Frame, np.ndarray]] | None = None
) -> list[Any]:
    """The visual meshes of ``frames`` ((frame, T_node_frame) pairs; default: the node's
    own frame) on the node, added to the scene once: one mesh of every shape that can be
    merged, the others (textured files) each on their own."""
    if node.visuals is None:
        node.visuals = []
        shapes = [
            (shape.geometry, T @ np.asarray(shape.T_link_shape, dtype=float))
            for frame, T in (frames if frames is not None else [(node.frame, np.eye(4))])
            if isinstance(frame, RigidBody)
            for shape in frame.visuals
        ]
        merged, alone = nodes.assets.merged_glb(shapes) if shapes else (None, [])
        documents: list[tuple[str, bytes | None, np.ndarray]] = [
            (f"{node.name}/~visuals", merged, np.eye(4))
        ]
        for i in alone:
            documents.append(
                (f"{node.name}/~visual_{i}", nodes.assets.glb(shapes[i][0]), shapes[i][1])
            )
        for name, glb, T in documents:
            if glb is None:
                continue
            wxyz, position = wxyz_position(T)
            node.visuals.append(
                nodes.server.scene.add_glb(
                    name,
                    glb,
                    wxyz=wxyz[0],
                    position=position[0],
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


def inverse(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def relative_poses(world: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """T_parent_frame of every node from the T_root_frame of it and of its parent."""
    out = world.copy()
    child = parents >= 0
    if child.any():
        T = world[parents[child]]
        inverse = np.zeros_like(T)
        inverse[:, :3, :3] = np.swapaxes(T[:, :3, :3], 1, 2)
        inverse[:, :3, 3] = -np.einsum("nij,nj->ni", inverse[:, :3, :3], T[:, :3, 3])
        inverse[:, 3, 3] = 1.0
        out[child] = inverse @ world[child]
    return out
