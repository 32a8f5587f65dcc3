"""The estimated articulation written as Kineverse operations (like a loaded URDF)."""

from __future__ import annotations

import numpy as np

from ..errors import EstimationError
from ..kinematics import (
    ArticulatedObject,
    BallJoint,
    Connect,
    FixedJoint,
    Joint,
    Limits,
    PathJoint,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    ScrewJoint,
)
from ..model import Append, Change, Create, Model, Path, PathLike
from ._estimate import Articulation, Edge
from ._families import FamilyFit
from ._path import breaks, power_form
from ._se3 import rotvec_matrix

__all__ = ["add_articulation", "articulation_operations"]


def _translation(p: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = p
    return out


def _joints(edge: Edge, prefix: Path) -> list[tuple[str, Joint]]:
    """(child link name, joint) from the parent towards the observed child."""
    fit = edge.fit
    if fit is None:
        raise EstimationError(f"{edge.parent} -> {edge.child}: {edge.reason}", part=edge.child)
    links, name = prefix / "links", str(prefix / "joints" / edge.child)
    parent, child = links / edge.parent, links / edge.child
    if fit.family == "fixed":
        return [(edge.child, FixedJoint(name, parent, child, origin=fit.offset))]
    if fit.family == "planar":  # in the plane through the rest position, then F's rotation
        assert fit.axis is not None
        pivot = f"{edge.child}__plane"
        normal = (float(fit.axis[0]), float(fit.axis[1]), float(fit.axis[2]))
        plane = PlanarJoint(
            name, parent, links / pivot, origin=_translation(fit.offset[:3, 3]), axis=normal
        )
        rotation = fit.offset.copy()
        rotation[:3, 3] = 0.0
        return [
            (pivot, plane),
            (edge.child, FixedJoint(f"{name}__offset", links / pivot, child, origin=rotation)),
        ]
    if fit.family == "spherical":  # a ball joint at the centre, then the offset to the part
        return _ball(fit, name, parent, child, links / f"{edge.child}__ball")
    q = fit.values[fit.inliers]
    limits = Limits(lower=float(q.min()), upper=float(q.max()))
    if fit.family == "path":  # F · M(s), or seen from the child M(s)⁻¹ · F⁻¹
        assert fit.controls is not None
        coefficients = tuple(tuple(row) for row in power_form(fit.controls).tolist())
        spans = tuple(breaks().tolist())
        if not fit.inverse:
            path = PathJoint(name, parent, child, fit.offset, spans, coefficients, limits=limits)
            return [(edge.child, path)]
        pivot = f"{edge.child}__path"
        path = PathJoint(
            name, parent, links / pivot, np.eye(4), spans, coefficients, limits, reverse=True
        )
        rest = np.linalg.inv(fit.offset)
        return [
            (pivot, path),
            (edge.child, FixedJoint(f"{name}__offset", links / pivot, child, origin=rest)),
        ]
    if fit.family == "prismatic":
        a = fit.offset[:3, :3].T @ fit.axis
        axis = (float(a[0]), float(a[1]), float(a[2]))
        joint = PrismaticJoint(name, parent, child, origin=fit.offset, axis=axis, limits=limits)
        return [(edge.child, joint)]
    # rotation about a line through fit.origin: a joint frame on the line, then the offset
    pivot = f"{edge.child}__axis"
    assert fit.axis is not None and fit.origin is not None
    origin, axis = _translation(fit.origin), (fit.axis[0], fit.axis[1], fit.axis[2])
    pivot_path = links / pivot
    moving: Joint
    if fit.family == "screw":
        moving = ScrewJoint(
            name, parent, pivot_path, origin=origin, axis=axis, limits=limits, pitch=fit.pitch
        )
    else:
        moving = RevoluteJoint(name, parent, pivot_path, origin=origin, axis=axis, limits=limits)
    offset = _translation(-fit.origin) @ fit.offset
    return [
        (pivot, moving),
        (edge.child, FixedJoint(f"{name}__offset", links / pivot, child, origin=offset)),
    ]


def _ball(
    fit: FamilyFit, name: str, parent: Path, child: Path, pivot: Path
) -> list[tuple[str, Joint]]:
    """A :class:`~kineverse.kinematics.BallJoint` at the centre whose ``cone_limit`` is the
    largest observed tilt of the pivot's z axis, then the fixed offset to the part."""
    assert fit.origin is not None
    tilt = [rotvec_matrix(w)[2, 2] for w in fit.values[fit.inliers]]
    cone = float(np.arccos(np.clip(tilt, -1.0, 1.0)).max()) if tilt else None
    ball = BallJoint(name, parent, pivot, origin=_translation(fit.origin), cone_limit=cone)
    offset = _translation(-fit.origin) @ fit.offset
    return [
        (pivot.name, ball),
        (child.name, FixedJoint(f"{name}__offset", pivot, child, origin=offset)),
    ]


def articulation_operations(articulation: Articulation, prefix: PathLike) -> list[Change]:
    """The tagged operations that build ``articulation`` under ``prefix``: ``create
    <prefix>``, ``create <prefix>/links/<part>``, ``create <prefix>/joints/<part>`` and
    ``connect <parent link> <child link>`` as for a URDF. A revolute or screw edge gets a
    frame ``<part>__axis`` on its axis and a fixed joint ``<part>__offset`` to the part;
    a planar edge a :class:`~kineverse.kinematics.PlanarJoint` to a frame
    ``<part>__plane`` (its DoFs ``x``, ``y``, ``theta``) and the same offset joint; a
    path edge a :class:`~kineverse.kinematics.PathJoint` (through a frame
    ``<part>__path`` when the path is seen from its child).
    1-DoF joint limits are the inliers' observed range.

    Raises:
        EstimationError: a tree edge is not identifiable.
    """
    prefix = Path(prefix)
    root = prefix / "links" / articulation.root
    changes: list[Change] = [
        Append(
            f"create {prefix}",
            Create(prefix, ArticulatedObject(str(prefix), root=articulation.root)),
        ),
        Append(f"create {root}", Create(root, RigidBody())),
    ]
    for edge in articulation.edges:
        for link, joint in _joints(edge, prefix):
            path = prefix / "links" / link
            jpath = Path(joint.name)
            changes.append(Append(f"create {path}", Create(path, RigidBody())))
            changes.append(Append(f"create {jpath}", Create(jpath, joint)))
            changes.append(
                Append(f"connect {joint.parent} {path}", Connect(jpath, joint.parent, path))
            )
    return changes


def add_articulation(model: Model, articulation: Articulation, prefix: PathLike) -> Path:
    """Apply :func:`articulation_operations` to ``model``; returns the object's path."""
    model.change(articulation_operations(articulation, prefix))
    return Path(prefix)
