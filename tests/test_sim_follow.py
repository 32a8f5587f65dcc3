"""The simulator follows the served model: an object uploaded, removed or changed while
it runs is rebuilt into the MuJoCo scene, the rest keeping its state."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from kineverse.kinematics import (
    Box,
    Connect,
    FixedJoint,
    Frame,
    Limits,
    PrismaticJoint,
    RigidBody,
    Shape,
    insert_joint,
    load_urdf,
)
from kineverse.model import Append, Create, Delete, Model, Replace
from kineverse.sim import Opening, Renderer, SimKeys, Simulation, SimulatorNode
from robots import URDFS
from test_network import wait_for

DOOR = "microwave/joints/door_joint"
BUTTON = "microwave/joints/button_joint"


def placed(model: Model, name: str, prefix: str, x: float) -> Model:
    """``name``'s URDF loaded at ``prefix``, its root fixed to the world at (x, 0, 0)."""
    load_urdf(model, URDFS[name], prefix=prefix)
    root = f"{prefix}/links/{model.get(prefix).root}"
    T = np.eye(4)
    T[0, 3] = x
    joint = FixedJoint(f"{prefix}/joints/place", "world", root, origin=T)
    insert_joint(model, joint.name, joint, after=f"create {root}")
    return model


def world() -> Model:
    model = Model()
    model.append("create world", Create("world", Frame()))
    return model


def ops(model: Model, prefix: str) -> list[Append]:
    """The operations of the object at ``prefix`` (what uploading it sends)."""
    return [Append(t, op) for t, op in model.operations if t.split(" ")[-1].startswith(prefix)]


def removal(model: Model, prefix: str) -> list[Delete]:
    return [Delete(a.tag) for a in reversed(ops(model, prefix))]


def button_limited_to(model: Model, upper: float) -> Replace:
    tag = f"create {BUTTON}"
    joint = model.get(BUTTON)
    limits = Limits(lower=joint.limits.lower, upper=upper, velocity=joint.limits.velocity)
    changed = PrismaticJoint(joint.name, joint.parent, joint.child, origin=joint.origin,
                             axis=joint.axis, limits=limits)  # fmt: skip
    return Replace(tag, Create(BUTTON, changed))


def test_a_rebuilt_scene_keeps_the_state_of_what_persists():
    model = placed(world(), "microwave", "microwave", 1.0)
    sim = Simulation(model)
    renderer = Renderer(sim, width=80, height=60, lookat=(0.0, 0.0, 0.3))
    before = renderer.render()
    sim.schedule([Opening(DOOR, 1.0, 0.0, ramp=0.1)])
    sim.advance(0.5)
    door = sim.positions([DOOR])[DOOR]
    assert door == pytest.approx(1.0, abs=1e-6)

    placed(model, "microwave", "oven", -1.0)  # a second object appears
    change = sim.rebuild(model)
    assert change.added == ("oven",) and not change.removed
    assert "oven/joints/door_joint" in change.added_dofs
    assert sim.time == pytest.approx(0.5) and sim.positions([DOOR])[DOOR] == door
    after = renderer.render()  # the renderer follows the rebuilt scene
    assert after.shape == before.shape and np.abs(after.astype(int) - before).max() > 0
    sim.set_positions({"oven/joints/door_joint": 0.5})
    sim.advance(0.2)

    model.change([button_limited_to(model, 0.004)])  # a changed limit
    change = sim.rebuild(model)
    assert not change.added and not change.removed
    assert sim.mj.joint(BUTTON).range[1] == pytest.approx(0.004)
    assert sim.positions(["oven/joints/door_joint"])["oven/joints/door_joint"] == pytest.approx(
        0.5, abs=1e-3
    )

    model.change(removal(model, "oven"))  # removed again
    change = sim.rebuild(model)
    assert change.removed == ("oven",) and "oven/joints/door_joint" in change.removed_dofs
    assert sim.positions([DOOR])[DOOR] == pytest.approx(door, abs=1e-3)
    sim.advance(0.2)
    assert sim.positions([DOOR])[DOOR] == pytest.approx(door, abs=1e-3)
    renderer.close()


def test_the_node_follows_uploads_changes_and_removals_on_the_server(served_world):
    session, writer = served_world
    start = placed(placed(world(), "testbot", "testbot", 0.0), "microwave", "microwave", 1.5)
    writer.submit([Append(t, op) for t, op in start.operations])
    statuses: list[dict] = []
    keys = SimKeys("test")
    listener = session.declare_subscriber(
        keys.status, lambda s: statuses.append(json.loads(s.payload.to_bytes()))
    )
    node = SimulatorNode(
        session, "test", robot="testbot", camera="base_link", realtime_factor=0.0,
        openings=[Opening("door_joint", 1.2, 0.05, ramp=0.1)],
    )  # fmt: skip
    runner = threading.Thread(target=node.run, kwargs={"duration": None})
    runner.start()
    rebuilt = [s for s in statuses if s.get("event") == "rebuilt"]
    try:
        assert wait_for(lambda: node.sim.time > 0.5, timeout=20)
        door = node.sim.positions([DOOR])[DOOR]
        assert door == pytest.approx(1.2, abs=1e-3)

        oven = placed(world(), "microwave", "oven", -1.5)  # uploaded while running
        writer.submit(ops(oven, "oven"))
        assert wait_for(lambda: "oven" in map(str, node.passive), timeout=20)
        local = writer.model
        writer.submit([button_limited_to(local, 0.004)])  # an existing object changed
        assert wait_for(lambda: node.sim.mj.joint(BUTTON).range[1] == 0.004, timeout=20)
        knob = PrismaticJoint(
            "oven/joints/knob_joint",
            "oven/links/body",
            "oven/links/knob",
            axis=(0.0, 0.0, 1.0),
            limits=Limits(lower=0.0, upper=0.01),
        )
        box = RigidBody(visuals=(Shape(Box((0.03, 0.03, 0.03))),))
        writer.submit([
            Append("create oven/links/knob", Create("oven/links/knob", box)),
            Append("create oven/joints/knob_joint", Create(knob.name, knob)),
            Append("connect oven/links/body oven/links/knob",
                   Connect(knob.name, "oven/links/body", "oven/links/knob")),
        ])  # a new joint in an object  # fmt: skip
        assert wait_for(lambda: "oven/joints/knob_joint" in node.sim.joints, timeout=20)
        writer.submit(removal(writer.model, "oven"))
        assert wait_for(lambda: "oven" not in map(str, node.passive), timeout=20)
        assert node.sim.positions([DOOR])[DOOR] == pytest.approx(door, abs=1e-3)
    finally:
        node.stop()
        runner.join(timeout=10)
        node.close()
        listener.undeclare()
    rebuilt = [s for s in statuses if s.get("event") == "rebuilt"]
    assert [r["added"] for r in rebuilt if r["added"]] == [["oven"]]
    assert [r["removed"] for r in rebuilt if r["removed"]] == [["oven"]]
    assert all(r["version"] > 0 for r in rebuilt) and len(rebuilt) == len(node.rebuilds) >= 4
