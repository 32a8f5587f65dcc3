"""A new joint type in a few lines: a wheel rolling without slipping.

A joint implements ``motion()`` (T_joint_child as an expression of its DoF) and
``dofs()``; everything else — connecting, forward kinematics, gradients, the QP — works on
it unchanged. Run: ``python examples/03_custom_joint.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import kineverse.math as km
from kineverse.kinematics import Connect, Frame, Joint
from kineverse.model import Create, Model, Path


@dataclass(frozen=True, eq=False)
class RollingJoint(Joint):
    """Rotation q about y with translation radius·q along x [m]: rolling, no slip."""

    radius: float = 0.1

    def dofs(self) -> tuple[km.Symbol, ...]:
        return (self.symbol(),)

    def motion(self) -> km.Expr:
        return km.translation(self.radius * self.symbol(), 0, 0) @ km.rotation_y(self.symbol())


def main() -> dict[str, float]:
    model = Model()
    model.append("create world", Create("world", Frame()))
    model.append("create wheel", Create("wheel", Frame()))
    model.append(
        "create roll",
        Create("roll", RollingJoint("roll", Path("world"), Path("wheel"), radius=0.2)),
    )
    model.append("connect world wheel", Connect("roll", "world", "wheel"))

    pose = model.get("wheel/pose")
    q = km.Position("roll")
    x_after_half_turn = float(km.compile({"T": pose}, args=[q])(np.array([np.pi]))["T"][0, 3])
    print(f"after half a turn the wheel moved {x_after_half_turn:.4f} m (π·r = {np.pi * 0.2:.4f})")
    print("dx/dq̇ =", km.gradient(km.position_of(pose)[0])[q.derivative()])
    return {"x": x_after_half_turn}


if __name__ == "__main__":
    main()
