"""The PR2 reaches into an open drawer of the IAI kitchen without touching its walls.

A QP drives the right gripper's tool frame to a point inside the opened
``sink_area_left_upper_drawer_main`` (opened 0.4 m), with collision-avoidance rows
(:class:`kineverse.motion.CollisionAvoidance`) keeping every right-arm link at least
``d_min`` from the kitchen. Every cycle the smallest exact distance between the arm and
the kitchen (robot hulls against the kitchen's triangle BVHs, or its convex parts with
``mesh_modes={"kitchen": "auto"}``) is recorded; the same reach
without the rows is the control run. ``main()`` writes a plot of both.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import assets
from .. import math as km
from ..kinematics import load_urdf
from ..model import Model, Set

DRAWER = "kitchen/links/sink_area_left_upper_drawer_main"
DRAWER_JOINT = km.Position("kitchen/joints/sink_area_left_upper_drawer_main_joint")
TOOL = "pr2/links/r_gripper_tool_frame"
#: start: the right arm folded up in front of the chest [rad, m]
START = {
    "torso_lift_joint": 0.2,
    "r_shoulder_pan_joint": -0.5,
    "r_shoulder_lift_joint": -0.3,
    "r_upper_arm_roll_joint": -1.5,
    "r_elbow_flex_joint": -1.4,
    "r_forearm_roll_joint": 0.0,
    "r_wrist_flex_joint": -0.8,
    "r_wrist_roll_joint": 0.0,
}
ARM = tuple(START)
#: the goal in the drawer's frame: 15 cm behind its centre, 3 cm below it [m]
GOAL_IN_DRAWER = (0.15, 0.0, -0.03)


def world(
    opening: float = 0.4,
    base_x: float = 0.3,
    rule_samples: int = 1000,
    mesh_modes: Mapping[Any, Any] | None = None,
) -> tuple[Model, Any, dict]:
    """The kitchen and a PR2 standing in front of the drawer (with its collision rules,
    generated from ``rule_samples`` configurations), its collision scene and the start
    state (drawer opened ``opening`` [m])."""
    from ..geometry import CollisionScene, collision_rules
    from ..kinematics import SetCollisionRules

    kitchen = assets.urdf("iai_kitchen")

    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(model, kitchen, prefix="kitchen", copy_visuals_to_collisions=True)
        load_urdf(model, assets.urdf("pr2"), prefix="pr2")
    model.insert_after(
        "create pr2/links/base_footprint",
        "place pr2",
        Set("pr2/links/base_footprint/pose", km.translation(base_x, 0.87, 0)),
    )
    rules = collision_rules(model, "pr2", samples=rule_samples)
    model.append("collision rules pr2", SetCollisionRules("pr2", rules))
    scene = CollisionScene(model, mesh_modes=mesh_modes, on_error="warn")
    state: dict[km.Symbol, float] = {s: 0.0 for s in scene.symbols}
    state.update({km.Position(f"pr2/joints/{j}"): v for j, v in START.items()})
    state[DRAWER_JOINT] = opening
    return model, scene, state


def reach(
    model: Model,
    scene: Any,
    state: dict,
    *,
    avoid: bool = True,
    d_min: float = 0.02,
    dt: float = 0.05,
    iterations: int = 300,
    max_rows: int = 16,
    clock: Any = time.perf_counter,
) -> dict[str, Any]:
    """Run the reach; returns per cycle the smallest arm–kitchen distance (exact queries
    of the scene's geometry), the remaining distance to the goal, and the time of a cycle
    (poses, avoidance rows, matrices, solve) in µs on ``clock``."""
    from ..motion import CollisionAvoidance, QPController, SoftConstraint, collect_problem

    state = dict(state)
    drawer = km.subs(km.as_expr(model.get(f"{DRAWER}/pose")), {DRAWER_JOINT: state[DRAWER_JOINT]})
    goal = np.asarray((drawer @ km.point3(*GOAL_IN_DRAWER)).to_numpy()).ravel()[:3]
    tool = km.position_of(model.get(f"{TOOL}/pose"))
    goals = [
        SoftConstraint(f"goal {'xyz'[i]}", goal[i], goal[i], tool[i], weight=10.0) for i in range(3)
    ]
    arm = {km.Position(f"pr2/joints/{j}") for j in ARM}
    controlled, constraints = collect_problem(model, [tool[i] for i in range(3)])
    controlled = [c for c in controlled if c.symbol.integral() in arm]
    constraints = {
        k: c
        for k, c in constraints.items()
        if not (c.symbols - {s for p in arm for s in (p, p.derivative())})
    }
    rows = None
    if avoid:
        rows = CollisionAvoidance(
            scene,
            [c.symbol for c in controlled],
            [f"pr2/links/{n}" for n in _arm_links(model)],
            d_min=d_min,
            query_distance=d_min + 0.1,
            max_rows=max_rows,
            against="kitchen",
        )
        constraints = {**constraints, **rows.constraints}
    qp = QPController(
        controlled, constraints, goals, dt=dt, parameters=rows.parameters if rows else ()
    )
    arm_bodies = [f"pr2/links/{n}" for n in _arm_links(model)]
    distances, remaining, cycle_us = [], [], []
    for _ in range(iterations):
        start = clock()  # a cycle: poses, rows, solve
        scene.update(state)
        params = rows.parameter_values(state, dt) if rows else None
        u = qp.solve(state, parameters=params, dt=dt)
        cycle_us.append((clock() - start) * 1e6)
        distances.append(_arm_clearance(scene, arm_bodies))
        for s, v in u.items():
            state[s.integral()] = state.get(s.integral(), 0.0) + v * dt
        remaining.append(float(qp.violation(state, parameters=params)))
    scene.update(state)
    distances.append(_arm_clearance(scene, arm_bodies))
    return {
        "min_distance": distances,
        "goal_error": remaining,
        "cycle_us": cycle_us,
        "state": state,
    }


def _arm_links(model: Model) -> list[str]:
    links = model.get("pr2").links
    keep = ("r_upper_arm", "r_elbow", "r_forearm", "r_wrist", "r_gripper")
    return [n for n, link in links.items() if link.collisions and n.startswith(keep)]


def _arm_clearance(scene: Any, arm: list[str]) -> float:
    """The smallest exact distance between the arm's bodies and the kitchen's."""
    near = [
        cp.distance
        for cp in scene.pairs_within(0.3, between=("pr2", "kitchen"))
        if str(cp.body_a) in arm or str(cp.body_b) in arm
    ]
    return min(near, default=0.3)


def main(
    out: str | FilePath = "drawer_reach.png", *, iterations: int = 300, kitchen_mode: str = "bvh"
) -> dict:
    """Reach with and without avoidance rows, plot the clearance, return a summary
    (``kitchen_mode``: the kitchen's mesh mode, ``"bvh"`` or ``"auto"``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model, scene, state = world(mesh_modes={"kitchen": kitchen_mode})
    runs = {
        name: reach(model, scene, state, avoid=avoid, iterations=iterations)
        for name, avoid in (("with avoidance", True), ("without", False))
    }
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for name, run in runs.items():
        top.plot(np.array(run["min_distance"]) * 1e3, label=name)
        bottom.plot(run["goal_error"], label=name)
    top.axhline(20, color="k", ls="--", lw=0.8, label="d_min")
    top.set_ylabel("arm–kitchen distance [mm]")
    bottom.set_ylabel("goal error [m]")
    bottom.set_xlabel("cycle (Δt = 0.05 s)")
    top.legend()
    top.set_title("PR2 reaching into the open drawer")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return {
        "figure": str(out),
        **{
            name: {
                "min_distance_m": float(min(run["min_distance"])),
                "final_goal_error_m": float(run["goal_error"][-1]),
                "cycle_us_median": float(np.median(run["cycle_us"])),
            }
            for name, run in runs.items()
        },
    }
