"""Load a robot and compute forward kinematics.

Loads the Fetch robot shipped with Kineverse (``kineverse.assets``), compiles every link
pose into one C function and prints the gripper's pose at a configuration, together with
the gripper position's Jacobian w.r.t. the arm's joint velocities. Run:
``python examples/01_forward_kinematics.py``.
"""

from __future__ import annotations

import warnings

import numpy as np

import kineverse.math as km
from kineverse import assets
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model


def main() -> dict[str, list[float]]:
    model = Model()
    with warnings.catch_warnings():  # upstream lacks one visual mesh (base_link.dae)
        warnings.simplefilter("ignore", RuntimeWarning)
        fetch = load_urdf(model, assets.urdf("fetch"), prefix="fetch")
    fk = ForwardKinematics(model, fetch)  # all link poses, one compiled function
    q = fk.vector({"torso_lift_joint": 0.2, "shoulder_lift_joint": -0.5, "elbow_flex_joint": 1.0})
    T_base_gripper = fk.poses(q)["gripper_link"]
    print("gripper position [m]:", np.round(T_base_gripper[:3, 3], 4) + 0.0)

    # The same pose as an expression: its Jacobian w.r.t. the joint velocities.
    p = km.position_of(model.get("fetch/links/gripper_link/pose"))
    arm = [km.Velocity(f"fetch/joints/{j}") for j in ("shoulder_pan_joint", "elbow_flex_joint")]
    jac = km.compile({"J": km.jacobian(p[:3], arm)}, args=list(fk.symbols))
    print("dp/d(shoulder_pan, elbow_flex):\n", np.round(jac(q)["J"], 4) + 0.0)
    return {"gripper": [float(v) for v in T_base_gripper[:3, 3]]}


if __name__ == "__main__":
    main()
