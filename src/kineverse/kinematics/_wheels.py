"""Reading a differential drive's wheels from a loaded robot: which joints, radius, track."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, KineverseError, MissingExtraError
from ..model import Model, Path, PathLike
from ._joints import RevoluteJoint
from ._mesh_files import load_mesh
from ._types import ArticulatedObject, Cylinder, Mesh, Sphere

__all__ = ["WheelSetup", "find_wheels"]


@dataclass(frozen=True)
class WheelSetup:
    """A differential drive's wheels: the (left, right) joint paths, the wheel ``radius`` r
    and the ``separation`` L (track width) [m], and how they were found."""

    left: Path
    right: Path
    radius: float
    separation: float
    source: str


def find_wheels(
    model: Model, obj: PathLike, *, joints: tuple[str, str] | None = None
) -> WheelSetup:
    """The wheels of the robot at ``obj``: two revolute/continuous joints named ``*wheel*``
    on the root link (or the given ``joints``, names or paths) turning about the root's
    y axis. The left one has the larger y; L = |y_l − y_r|; r = the largest distance of
    the wheel link's collision (else visual) geometry from its axis (cylinder, sphere or
    mesh; meshes need trimesh). Raises :class:`KineverseError` saying what to pass
    instead when the URDF does not tell."""
    robot: ArticulatedObject = model.get(obj)
    root = Path(obj) / "links" / robot.root
    if joints is None:
        found = [
            j
            for n, j in robot.joints.items()
            if "wheel" in n.lower() and isinstance(j, RevoluteJoint) and j.mimic is None
        ]
    else:
        found = [_joint(robot, name, obj) for name in joints]
    if len(found) != 2:
        names = ", ".join(sorted(str(j.name) for j in found)) or "none"
        raise KineverseError(
            f"{obj}: expected two wheel joints, found {names}; pass --wheel-joints LEFT,RIGHT "
            f"(or --wheel-radius and --wheel-separation)"
        )
    axles = []
    for j in found:
        axis = j.origin[:3, :3] @ np.asarray(j.axis)
        if j.parent != root or abs(abs(axis[1]) - 1.0) > 1e-6:
            raise KineverseError(
                f"{j.name}: a wheel must sit on the root link {root} and turn about its y "
                f"axis; pass --wheel-radius and --wheel-separation"
            )
        axles.append(float(j.origin[1, 3]))
    left, right = (found[0], found[1]) if axles[0] > axles[1] else (found[1], found[0])
    radius = _radius(model, left)
    return WheelSetup(
        Path(left.name),
        Path(right.name),
        radius,
        abs(axles[0] - axles[1]),
        f"wheels {Path(left.name)[-1]}/{Path(right.name)[-1]}, radius from "
        f"{Path(left.child)[-1]}'s geometry",
    )


def _joint(robot: ArticulatedObject, name: str, obj: PathLike) -> RevoluteJoint:
    key = Path(name)[-1]
    joint = robot.joints.get(key)
    if not isinstance(joint, RevoluteJoint):
        raise KineverseError(
            f"{obj}: no revolute or continuous joint {name!r}; its joints are: "
            f"{', '.join(sorted(robot.joints))}"
        )
    return joint


def _radius(model: Model, joint: RevoluteJoint) -> float:
    link = model.get(joint.child)
    axis = np.asarray(joint.axis)  # in the child's frame (the joint frame)
    for shapes in (link.collisions, link.visuals):
        radii = [r for s in shapes if (r := _shape_radius(s, axis)) is not None]
        if radii:
            return max(radii)
    raise KineverseError(f"{joint.child}: no geometry gives the wheel radius; pass --wheel-radius")


def _shape_radius(shape: object, axis: np.ndarray) -> float | None:
    geometry, T = shape.geometry, np.asarray(shape.T_link_shape)  # type: ignore[attr-defined]
    if isinstance(geometry, Sphere):
        points = T[:3, 3][None, :] + geometry.radius * np.vstack([np.eye(3), -np.eye(3)])
    elif isinstance(geometry, Cylinder):
        if abs(abs(float(T[:3, 2] @ axis)) - 1.0) > 1e-6:
            return None  # a cylinder not along the axle is no wheel tread
        return float(geometry.radius + np.linalg.norm(np.cross(T[:3, 3], axis)))
    elif isinstance(geometry, Mesh):
        try:
            local = load_mesh(geometry).vertices
        except (GeometryError, MissingExtraError):  # unreadable mesh: no radius from it
            return None
        points = local @ T[:3, :3].T + T[:3, 3]
    else:
        return None
    return float(np.max(np.linalg.norm(np.cross(points, axis), axis=1)))
