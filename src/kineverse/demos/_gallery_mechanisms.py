"""The gallery's mechanisms: crank-slider, the locked compartment door, screw and ball
joints, the faucet (thesis eq. 4.10–4.11)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import math as km
from ..kinematics import BallJoint, Connect, RevoluteJoint, RigidBody, ScrewJoint
from ..model import Create, Model, Path, SetConstraint
from ._gallery_draw import mesh_visuals, numeric

#: crank radius r and connecting-rod length d of the crank-slider [m]
CRANK_R, ROD_D = 0.05, 0.15


def crank_slider() -> tuple[Model, dict, Callable[[], bool]]:
    theta = km.Position("piston/crank")
    pin = km.point3(CRANK_R * km.sin(theta), 0, CRANK_R * km.cos(theta))
    height = CRANK_R * km.cos(theta) + km.sqrt(ROD_D**2 - (CRANK_R * km.sin(theta)) ** 2)
    m = Model()
    m.append("create piston", Create("piston", {"links": {}}))
    m.append("crank", Create("piston/links/crank", RigidBody(pose=km.rotation_y(theta))))
    m.append(
        "pin",
        Create(
            "piston/links/pin",
            RigidBody(
                parent=Path("piston/links/crank"), pose=km.translation(pin[0], pin[1], pin[2])
            ),
        ),
    )
    m.append(
        "piston",
        Create(
            "piston/links/piston",
            RigidBody(
                parent=Path("piston/links/pin"),
                pose=km.translation(0, 0, height),
                visuals=mesh_visuals("piston.obj"),
            ),
        ),
    )
    tilt = km.atan2(-pin[0], height - pin[2])  # the rod points from the pin to the piston
    m.append(
        "rod",
        Create(
            "piston/links/rod",
            RigidBody(
                pose=km.translation(pin[0], pin[1], pin[2]) @ km.rotation_y(tilt),
                visuals=mesh_visuals("connecting_rod.obj"),
            ),
        ),
    )

    def check() -> bool:  # the rod keeps its length and the height has the closed form
        for t in np.linspace(0, 2 * np.pi, 25):
            s = {theta: t}
            p = numeric(m.get("piston/links/pin/pose"), s)[:3, 3]
            h = numeric(m.get("piston/links/piston/pose"), s)[:3, 3]
            closed = CRANK_R * np.cos(t) + np.sqrt(ROD_D**2 - CRANK_R**2 * np.sin(t) ** 2)
            if abs(np.linalg.norm(h - p) - ROD_D) > 1e-12 or abs(h[2] - closed) > 1e-12:
                return False
        return True

    return m, {theta: 0.6}, check


#: the compartment door: the handle unlocks the door beyond this angle [rad]
UNLOCK = 0.6


def locked_door() -> tuple[Model, dict, Callable[[], bool]]:
    door, handle = km.Position("compartment/door"), km.Position("compartment/handle")
    m = Model()
    m.append("create", Create("compartment", {"links": {}, "joints": {}, "limits": {}}))
    m.append(
        "base", Create("compartment/links/body", RigidBody(visuals=mesh_visuals("compartment.obj")))
    )
    m.append(
        "create door",
        Create("compartment/links/door", RigidBody(visuals=mesh_visuals("compartment_door.obj"))),
    )
    m.append(
        "create handle",
        Create(
            "compartment/links/handle", RigidBody(visuals=mesh_visuals("compartment_handle.obj"))
        ),
    )
    m.append(
        "door joint",
        Create(
            "compartment/joints/door",
            RevoluteJoint(
                "compartment/door",
                Path("compartment/links/body"),
                Path("compartment/links/door"),
                km.translation(0.25, -0.2, 0),
                axis=(0, 0, 1),
            ),
        ),
    )
    m.append(
        "handle joint",
        Create(
            "compartment/joints/handle",
            RevoluteJoint(
                "compartment/handle",
                Path("compartment/links/door"),
                Path("compartment/links/handle"),
                km.translation(0.02, 0.35, 0.1),
                axis=(1, 0, 0),
            ),
        ),
    )
    m.append(
        "connect door",
        Connect("compartment/joints/door", "compartment/links/body", "compartment/links/door"),
    )
    m.append(
        "connect handle",
        Connect("compartment/joints/handle", "compartment/links/door", "compartment/links/handle"),
    )
    # eq. 4.5–4.7 in spirit: the door always closes, opens only while the handle is turned
    m.append(
        "door lock",
        SetConstraint(
            "compartment/limits/door_speed", -0.5, 0.5 * km.gt(handle, UNLOCK), door.derivative()
        ),
    )
    m.append("door range", SetConstraint("compartment/limits/door", 0.0, 1.6, door))
    m.append("handle range", SetConstraint("compartment/limits/handle", 0.0, 1.0, handle))

    def check() -> bool:
        from ..motion import ControlledValue, QPController, SoftConstraint, run

        cons = m.constraints_affecting([door, handle, door.derivative()])
        controlled = [ControlledValue(door.derivative(), weight=0.01)]
        goal = [SoftConstraint("open", 1.2, 1.2, door, 1.0)]
        ctrl = QPController(controlled, cons, goal, dt=0.1, backend="casadi")
        stuck = run(ctrl, {door: 0.0, handle: 0.0}, iterations=50)
        opened = run(ctrl, {door: 0.0, handle: 0.8}, iterations=50)
        close = QPController(
            controlled, cons, [SoftConstraint("close", 0, 0, door, 1.0)], dt=0.1, backend="casadi"
        )
        closed = run(close, {door: 1.2, handle: 0.0}, iterations=50)
        return (
            stuck.state[door] < 1e-6
            and abs(opened.state[door] - 1.2) < 1e-3
            and closed.state[door] < 1e-3
        )

    return m, {door: 0.7, handle: 0.8}, check


def screw_and_ball() -> tuple[Model, dict, Callable[[], bool]]:
    m = Model()
    m.append("create", Create("mech", {"links": {}, "joints": {}}))
    looks = {
        "base": mesh_visuals("screw_thread.obj")
        + mesh_visuals("ball_joint_socket.obj", T=km.translation(0.3, 0, -0.3)),
        "nut": mesh_visuals("regular_nut.obj"),
        "ball": mesh_visuals("ball_joint.obj"),
    }
    for name in ("base", "nut", "ball"):
        m.append(f"create {name}", Create(f"mech/links/{name}", RigidBody(visuals=looks[name])))
    screw = ScrewJoint(
        "mech/screw", Path("mech/links/base"), Path("mech/links/nut"), axis=(0, 0, 1), pitch=0.01
    )
    ball = BallJoint(
        "mech/ball",
        Path("mech/links/base"),
        Path("mech/links/ball"),
        km.translation(0.3, 0, 0),
        cone_limit=0.8,
    )
    for name, joint in (("screw", screw), ("ball", ball)):
        m.append(f"joint {name}", Create(f"mech/joints/{name}", joint))
        m.append(f"connect {name}", Connect(f"mech/joints/{name}", "mech/links/base", joint.child))
    q = screw.symbol()
    state = {q: 6.0, **{s: 0.2 for s in ball.dofs()}}

    def check() -> bool:  # the nut advances pitch per radian
        z = numeric(m.get("mech/links/nut/pose"), {q: 2 * np.pi})[2, 3]
        return abs(z - 0.01 * 2 * np.pi) < 1e-12 and "cone" in ball.constraints

    return m, state, check


def faucet() -> tuple[Model, dict, Callable[[], bool]]:
    """A single-lever mixer tap: lifting the lever sets the flow, turning it the
    temperature — two separate expressions of the two handle angles (eq. 4.10–4.11)."""
    lift, turn = km.Position("faucet/lift"), km.Position("faucet/turn")
    lift_max, turn_max, cold, hot = 0.6, 0.8, 10.0, 60.0
    flow = km.clip(lift / lift_max, 0.0, 1.0)
    temperature = cold + (hot - cold) * (km.clip(turn, -turn_max, turn_max) + turn_max) / (
        2 * turn_max
    )
    m = Model()
    m.append("create", Create("faucet", {"links": {}, "flow": flow, "temperature": temperature}))
    m.append(
        "base", Create("faucet/links/base", RigidBody(visuals=mesh_visuals("faucet_base.obj")))
    )
    m.append(
        "handle",
        Create(
            "faucet/links/handle",
            RigidBody(
                parent=Path("faucet/links/base"),
                # on top of the base's column (the thesis' T(0, -0.006, 0.118)); the
                # lever points along -y, above the spout: lifting it turns about x
                pose=km.translation(0, -0.006, 0.118) @ km.rotation_z(turn) @ km.rotation_x(-lift),
                visuals=mesh_visuals("faucet_handle.obj"),
            ),
        ),
    )

    def check() -> bool:
        f, t = m.get("faucet/flow"), m.get("faucet/temperature")
        separate = km.free_symbols(f) == {lift} and km.free_symbols(t) == {turn}
        full = float(km.subs(f, {lift: lift_max})) == 1.0
        warm = abs(float(km.subs(t, {turn: 0.0})) - (cold + hot) / 2) < 1e-12
        return separate and full and warm

    return m, {lift: 0.4, turn: 0.3}, check
