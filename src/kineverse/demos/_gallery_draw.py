"""Drawing the gallery's models: visual meshes and frames in a 3-D matplotlib picture
(offscreen), and the numeric poses they are drawn at."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import assets
from .. import math as km
from ..kinematics import Mesh, RigidBody, Shape, frames
from ..model import Model

MESHES = assets.ROOT / "kineverse_experiment_world" / "meshes"


def mesh_visuals(*files: str, T: Any = None) -> tuple[Shape, ...]:
    """Visual shapes from the thesis' mechanism meshes."""
    t = np.eye(4) if T is None else np.asarray(T, dtype=float)
    return tuple(Shape(Mesh(str(MESHES / f), uri=f), t) for f in files)


def symbols_of(pose: Any) -> frozenset[km.Symbol]:
    return km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()


def numeric(pose: Any, state: dict) -> np.ndarray:
    if not km.is_symbolic(pose):
        return np.asarray(pose, dtype=float)
    e = km.as_expr(pose)
    return km.subs(e, {s: state.get(s, 0.0) for s in km.free_symbols(e)}).to_numpy()


_MESHES: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
_MAX_FACES = 1500  # per mesh in a picture


def mesh_arrays(filename: str) -> tuple[np.ndarray, np.ndarray] | None:
    if filename not in _MESHES:
        try:
            import trimesh

            mesh: Any = trimesh.load(filename, force="mesh", process=False)
            faces = np.asarray(mesh.faces)
            step = max(1, len(faces) // _MAX_FACES)
            _MESHES[filename] = (np.asarray(mesh.vertices, dtype=float), faces[::step])
        except Exception:  # a picture without an unreadable mesh is still a picture
            _MESHES[filename] = None
    return _MESHES[filename]


def draw_visuals(
    ax: Any,
    body: RigidBody,
    pose: np.ndarray,
    *,
    color: str = "tab:gray",
    alpha: float = 0.35,
    within: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Draw a body's visual meshes at ``pose`` (those reaching into the box ``within``)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    drawn = []
    for shape in body.visuals:
        geometry = shape.geometry
        if not isinstance(geometry, Mesh):
            continue
        loaded = mesh_arrays(geometry.filename)
        if loaded is None:
            continue
        vertices, faces = loaded
        t = pose @ np.asarray(shape.T_link_shape)
        world = (vertices * np.asarray(geometry.scale)) @ t[:3, :3].T + t[:3, 3]
        if within is not None and (
            np.any(world.max(axis=0) < within[0]) or np.any(world.min(axis=0) > within[1])
        ):
            continue
        ax.add_collection3d(
            Poly3DCollection(world[faces], alpha=alpha, facecolor=color, edgecolor="none")
        )
        drawn.append(world)
    return drawn


def render(
    model: Model,
    state: dict,
    out: FilePath,
    title: str,
    *,
    meshes: bool = True,
    decorate: Callable[[Any, Model, dict], str] | None = None,
) -> FilePath:
    """Draw the visual meshes, every frame's origin and a line to its parent (3-D,
    offscreen); ``decorate(ax, model, state)`` adds to the picture and returns a caption."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = frames(model)
    poses = {p: numeric(f.pose, state) for p, f in found.items()}
    origin = {p: t[:3, 3] for p, t in poses.items()}
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    extent = [np.array(list(origin.values())) if origin else np.zeros((1, 3))]
    if meshes:
        for p, f in found.items():
            if isinstance(f, RigidBody):
                extent += draw_visuals(ax, f, poses[p])
    for p, f in found.items():
        if f.parent is not None and f.parent in origin:
            a, b = origin[f.parent], origin[p]
            ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color="tab:blue")
    pts = extent[0]
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=8, color="tab:orange")
    caption = decorate(ax, model, state) if decorate is not None else ""
    for line in ax.lines:  # what the decoration drew (and the links) stays inside the box
        extent.append(np.column_stack([np.asarray(c, dtype=float) for c in line.get_data_3d()]))
    allpts = np.vstack(extent)
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.05)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.set_zlabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(f"{title}\n{caption}" if caption else title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
