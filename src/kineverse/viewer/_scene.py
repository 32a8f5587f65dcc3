"""The viser scene of a model's bodies: a tree of nodes like the model's frame tree, each
node placed relative to its parent frame (T_parent_frame, as a TF tree does), so moving a
joint sends the poses of the frames right below it, not of every body it carries.

The visual meshes are drawn per rigid group: a frame that moves relative to its parent
(or has none) and the frames fixed to it below make one group, whose visual shapes are
one mesh on the moving frame's node (one draw call; textured files on their own). They
are added after the frames, so the tree and the panel show at once. Each node also
carries its collision shapes and its axes (both made when first shown)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import Frame
from ..model import Path
from ._assets import AssetCache
from ._shapes import (
    Node,
    add_axes,
    add_collisions,
    add_visuals,
    inverse,
    relative_poses,
    same_geometry,
    wxyz_position,
)

__all__ = ["BodyNodes"]

ROOT = "/kv"


def _label(path: Path) -> str:
    label = str(path.name or "root").replace("/", "|")
    return "_" + label if label.startswith("~") else label  # "~" marks a node's shapes


class BodyNodes:
    """Nodes of the frames in a viser scene, kept in step with a model by :meth:`sync`;
    :meth:`set_poses` takes poses in the model's root frame (T_root_frame)."""

    def __init__(
        self, server: Any, assets: AssetCache | None = None, *, shadows: bool = False
    ) -> None:
        self.server = server
        self.shadows = shadows
        self.assets = assets if assets is not None else AssetCache()
        self.nodes: dict[Path, Node] = {}  # parents before their children
        self.show_visuals = True
        self.show_collisions = False
        self.show_frames = False
        self.axes_length = 0.1
        self._labels: dict[str, set[str]] = {}  # viser parent name: labels in use
        self._pending: list[Path] = []  # group roots whose visual meshes are still to add
        #: The frames of each rigid group (by its root), the root first.
        self.groups: dict[Path, list[Path]] = {}
        self._group_nodes: dict[Path, tuple] = {}  # root: the nodes its meshes were made of
        self._root_of: dict[Path, Path] = {}
        self._index: dict[Path, int] = {}
        self._parents = np.zeros(0, dtype=int)
        self._world = np.zeros((0, 4, 4))
        self._sent = np.zeros((0, 4, 4))

    # -- structure -------------------------------------------------------------------------
    def sync(self, frames: Mapping[Path, Frame]) -> tuple[list[Path], list[Path]]:
        """Add the frames that are new, whose geometry changed or that hang from another
        parent now (with the frames below them); remove the ones gone. Visual meshes come
        with :meth:`add_pending` (the viewer adds them right after). Returns (added,
        removed) paths."""
        parent_of = {p: _parent(p, frames) for p in frames}
        stale: set[Path] = set()
        for path, node in self.nodes.items():  # parents first: a stale parent is seen first
            if (
                path not in frames
                or node.parent != parent_of[path]
                or node.parent in stale
                or not same_geometry(node.frame, frames[path])
            ):
                stale.add(path)
        for path in [p for p in self.nodes if p in stale]:
            node = self.nodes.pop(path)
            self._labels[node.name.rsplit("/", 1)[0]].discard(node.name.rsplit("/", 1)[1])
            if node.parent not in stale:
                node.root.remove()  # viser removes the nodes below it too
        self._pending = [p for p in self._pending if p in self.nodes]
        added: list[Path] = []
        for path in frames:
            self._add_with_parents(path, frames, parent_of, added)
        for path, frame in frames.items():
            self.nodes[path].frame = frame
        self._reindex(stale)
        self._regroup()
        return added, [p for p in stale if p not in frames]

    def _regroup(self) -> None:
        """Rigid groups anew; a group whose frames changed gets its meshes made again."""
        root_of: dict[Path, Path] = {}
        groups: dict[Path, list[Path]] = {}
        for path, node in self.nodes.items():  # parents first
            rigid = node.parent is not None and not _moves(node.frame)
            root_of[path] = root_of[node.parent] if rigid else path  # type: ignore[index]
            groups.setdefault(root_of[path], []).append(path)
        for root in [r for r in self._group_nodes if r not in groups]:
            del self._group_nodes[root]
        for root, members in groups.items():
            made_of = tuple(id(self.nodes[p]) for p in members)
            if self._group_nodes.get(root) != made_of:
                self._remake(root)
                self._group_nodes[root] = made_of
        for path, root in root_of.items():
            if path != root:
                self._drop_visuals(path)
                self.nodes[path].visuals = []  # drawn by its group's root
        self.groups, self._root_of = groups, root_of

    def _remake(self, root: Path) -> None:
        self._drop_visuals(root)
        if root not in self._pending:
            self._pending.append(root)

    def _drop_visuals(self, path: Path) -> None:
        node = self.nodes[path]
        for handle in node.visuals or ():
            handle.remove()
        node.visuals = None

    def _add_with_parents(
        self, path: Path, frames: Mapping[Path, Frame], parent_of: dict, added: list[Path]
    ) -> None:
        chain = []
        while path is not None and path not in self.nodes and path not in chain:
            chain.append(path)
            path = parent_of[path]
        for p in reversed(chain):
            self._add(p, frames[p], parent_of[p])
            added.append(p)

    def _add(self, path: Path, frame: Frame, parent: Path | None) -> None:
        base = self.nodes[parent].name if parent is not None else ROOT
        taken = self._labels.setdefault(base, set())
        label = _label(path)
        if label in taken:
            label = "|".join(path) or "root"
        k, unique = 1, label
        while unique in taken:
            k, unique = k + 1, f"{label}#{k}"
        taken.add(unique)
        name = f"{base}/{unique}"
        root = self.server.scene.add_frame(name, show_axes=False)
        self.nodes[path] = node = Node(frame, parent, name, root)
        if self.show_frames:
            add_axes(self, node)

    @property
    def pending(self) -> int:
        """Number of rigid groups whose visual meshes are not in the scene yet."""
        return len(self._pending)

    def add_pending(self, seconds: float | None = None) -> int:
        """Add the visual meshes (and collision shapes, if shown) of the groups that
        :meth:`sync` made or changed, for about ``seconds`` at most (None: all). Needs the
        frames' poses (:meth:`set_poses`) first. Returns how many groups wait still."""
        deadline = None if seconds is None else time.monotonic() + seconds
        while self._pending and (deadline is None or time.monotonic() < deadline):
            root = self._pending.pop(0)
            members = self.groups.get(root, [root])
            T_world = self._world[[self._index[p] for p in members]]
            placed = [bool(np.isfinite(T).all()) for T in T_world]
            T_root = inverse(T_world[0]) if placed[0] else None
            shapes = [  # unplaced frames come when placed (set_poses remakes the group)
                (self.nodes[p].frame, np.eye(4) if i == 0 else T_root @ T_world[i])
                for i, p in enumerate(members)
                if i == 0 or (T_root is not None and placed[i])
            ]
            add_visuals(self, self.nodes[root], shapes)
            if self.show_collisions:
                for path in members:
                    add_collisions(self, self.nodes[path])
        return len(self._pending)

    def clear(self) -> None:
        """Remove every node."""
        self.sync({})

    def _reindex(self, stale: set[Path]) -> None:
        old_world = {p: self._world[i] for p, i in self._index.items() if p in self.nodes}
        old_sent = {p: self._sent[i] for p, i in self._index.items() if p not in stale}
        self._index = {p: i for i, p in enumerate(self.nodes)}
        self._parents = np.array(
            [self._index[n.parent] if n.parent is not None else -1 for n in self.nodes.values()],
            dtype=int,
        )
        nan = np.full((4, 4), np.nan)
        self._world = np.array([old_world.get(p, nan) for p in self.nodes]).reshape(-1, 4, 4)
        self._sent = np.array([old_sent.get(p, nan) for p in self.nodes]).reshape(-1, 4, 4)

    # -- poses -----------------------------------------------------------------------------
    def set_poses(self, poses: Mapping[Path, np.ndarray], *, tolerance: float = 1e-9) -> int:
        """Place the frames at ``poses`` (T_root_frame; frames not given keep theirs). Only
        nodes whose pose relative to their parent changed are sent. Returns how many."""
        given = [(self._index[p], T) for p, T in poses.items() if p in self._index]
        if not given:
            return 0
        rows, values = zip(*given, strict=True)
        self._world[list(rows)] = np.asarray(values, dtype=float).reshape(-1, 4, 4)
        relative = relative_poses(self._world, self._parents)
        # NaN (never sent) compares as moved; a NaN pose (parent never placed) is not sent
        moved = ~(np.abs(relative - self._sent).reshape(-1, 16).max(axis=1) <= tolerance)
        moved &= np.isfinite(relative).reshape(-1, 16).all(axis=1)
        indices = np.flatnonzero(moved)
        if not len(indices):
            return 0
        wxyz, position = wxyz_position(relative[indices])
        nodes = list(self.nodes.values())
        self._remake_moved(indices)
        for j, i in enumerate(indices):
            nodes[i].root.wxyz = wxyz[j]
            nodes[i].root.position = position[j]
        self._sent[indices] = relative[indices]
        return len(indices)

    def _remake_moved(self, indices: np.ndarray) -> None:
        """A fixed frame that moved relative to its parent (placed for the first time, or
        a constant changed) is baked wrongly into its group's mesh: make it again."""
        paths = list(self.nodes)
        for i in indices:
            root = self._root_of.get(paths[i], paths[i])
            if root != paths[i] and self.nodes[root].visuals is not None:
                self._remake(root)

    def world_pose(self, path: Path) -> np.ndarray:
        """T_root_frame last given for ``path`` (NaN if none was)."""
        return self._world[self._index[path]].copy()

    # -- display ---------------------------------------------------------------------------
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
        for node in self.nodes.values():
            for handle in node.visuals or ():
                handle.visible = self.show_visuals
            if node.visuals is not None and (self.show_collisions or node.collisions):
                for handle in add_collisions(self, node):
                    handle.visible = self.show_collisions
            if self.show_frames or node.axes is not None:
                add_axes(self, node).visible = self.show_frames

    def frame_camera(self) -> bool:
        """Point the camera (new and connected clients) at the frames; False if none."""
        bounds = self.bounds()
        if bounds is None:
            return False
        lo, hi = bounds
        centre = (lo + hi) / 2
        size = max(float(np.max(hi - lo)), 1.0) + 1.0  # origins only: room for the meshes
        eye = tuple(centre + np.array([0.7, -1.0, 0.6]) * size)
        cameras = [self.server.initial_camera]
        cameras += [c.camera for c in self.server.get_clients().values()]
        for camera in cameras:  # position first: viser moves look_at along with it
            camera.position = eye
            camera.look_at = tuple(centre)
        return True

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Lower and upper corner of the frames' origins (None without frames)."""
        points = self._world[:, :3, 3]
        points = points[np.isfinite(points).all(axis=1)]
        if not len(points):
            return None
        return points.min(axis=0), points.max(axis=0)


def _parent(path: Path, frames: Mapping[Path, Frame]) -> Path | None:
    parent = frames[path].parent
    return parent if parent is not None and parent != path and parent in frames else None


def _moves(frame: Frame) -> bool:
    """Whether the frame's pose relative to its parent depends on a symbol."""
    T = frame.T_parent_frame
    return km.is_symbolic(T) and bool(km.free_symbols(T))
