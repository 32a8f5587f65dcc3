"""A QP controller moving a robot's gripper to a point.

The goal is three soft constraints (the gripper's position equals the target); the
controlled values and the joint limits come from the model (``collect_problem``), so the
same lines work for any robot. Each cycle solves one QP (DAQP) and integrates the
velocities for Δt. Run: ``python examples/04_qp_reach.py``.
"""

from __future__ import annotations

import numpy as np

import kineverse.math as km
from kineverse import assets
from kineverse.kinematics import load_urdf
from kineverse.model import Model
from kineverse.motion import QPController, SoftConstraint, collect_problem, run

TARGET = (0.3, 0.2, 0.4)  # [m] in the testbot's base frame


def main() -> dict[str, float]:
    model = Model()
    load_urdf(model, assets.urdf("testbot"), prefix="testbot")
    p = km.position_of(model.get("testbot/links/gripper_link/pose"))
    goals = [
        SoftConstraint(f"reach {a}", t, t, p[i], weight=1.0)
        for i, (a, t) in enumerate(zip("xyz", TARGET, strict=True))
    ]
    controlled, limits = collect_problem(model, [g.expr for g in goals], weight=0.01)
    controller = QPController(controlled, limits, goals, dt=0.05)
    start = {c.symbol.integral(): 0.0 for c in controlled}
    result = run(controller, start, iterations=400)

    reached = km.compile({"p": p[:3]}, args=list(start))(np.array([result.state[s] for s in start]))
    error = float(np.linalg.norm(reached["p"].ravel() - TARGET))
    print(f"{result.reason} after {result.iterations} cycles, distance to target {error:.2e} m")
    return {"error": error, "iterations": float(result.iterations)}


if __name__ == "__main__":
    main()
