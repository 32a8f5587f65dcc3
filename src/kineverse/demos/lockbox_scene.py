"""Bodies that draw the lockbox (for the viewer and recordings): a box whose lid turns by
``a`` [rad] and five bolts on its front that slide by ``b``…``f`` (0.15 m per unit).

The thesis' lockbox is abstract (six DoFs and logic); this geometry is ours, chosen so
every lock's state can be seen: a bolt slides right as its value grows.
"""

from __future__ import annotations

from .. import math as km
from ..kinematics import Box, Cylinder, RigidBody, Shape
from ..model import Model, Set

__all__ = ["add_lockbox_bodies"]

WIDTH, DEPTH, HEIGHT = 0.6, 0.4, 0.3
BOLT_TRAVEL = 0.15  # m per unit of a bolt's value


def add_lockbox_bodies(model: Model, symbols: dict[str, km.Symbol]) -> None:
    """Append the lockbox's bodies under ``lockbox/bodies`` (tag ``lockbox bodies``)."""
    a = symbols["a"]
    body = RigidBody(
        pose=km.translation(0, 0, HEIGHT / 2), visuals=(Shape(Box((WIDTH, DEPTH, HEIGHT))),)
    )
    # the lid turns about the hinge along the box's back top edge
    lid = RigidBody(
        pose=km.translation(0, DEPTH / 2, HEIGHT)
        @ km.rotation_x(-a)
        @ km.translation(0, -DEPTH / 2, 0.01),
        visuals=(Shape(Box((WIDTH, DEPTH, 0.02))),),
    )
    bodies = {"box": body, "lid": lid}
    rod = km.rotation_y(1.5707963267948966)  # cylinder axis along x
    for i, name in enumerate("bcdef"):
        z = HEIGHT * (0.85 - 0.17 * i)
        bodies[f"bolt_{name}"] = RigidBody(
            pose=km.translation(-WIDTH / 4 + BOLT_TRAVEL * symbols[name], -DEPTH / 2 - 0.02, z)
            @ rod,
            visuals=(Shape(Cylinder(0.015, WIDTH / 2)),),
        )
    model.append("lockbox bodies", Set("lockbox/bodies", bodies))
