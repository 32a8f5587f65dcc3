"""Learning an unknown object's articulation from the simulator's pose observations and
uploading it (issue 18 item 5): offline from a MuJoCo scene, and as network nodes."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import kineverse.math as km
from kineverse import assets
from kineverse.apps import LearnerNode
from kineverse.apps._learn_model import LearnedModel, learned_changes, part_shapes
from kineverse.errors import KineverseError
from kineverse.kinematics import Frame, PrismaticJoint, load_urdf
from kineverse.model import Append, Create, Model
from kineverse.sim import (
    LocalObject,
    Opening,
    PoseObserver,
    Simulation,
    SimulationError,
    SimulatorNode,
    local_model,
    parse_local_object,
)
from test_network import wait_for

CABINET = str(assets.urdf("cabinet"))
DRAWER = "cabinet/joints/drawer_joint"


def looking_at(target: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """A camera frame at ``eye`` whose x axis points at ``target``."""
    x = (target - eye) / np.linalg.norm(target - eye)
    y = np.cross([0.0, 0.0, 1.0], x)
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, np.cross(x, y), eye
    return T


def observed_rows(opening: Opening, seconds: float, alpha: float = 0.01) -> tuple[list, Model]:
    local = local_model([LocalObject(CABINET, "cabinet", 1.65, 2.95, np.pi)])
    sim = Simulation(local)
    sim.schedule([opening])
    observer = PoseObserver(alpha=alpha, seed=1)
    camera = looking_at(np.array([1.5, 2.5, 0.5]), np.array([0.0, 0.0, 1.3]))
    rows = []
    for _ in range(round(seconds * 30)):
        sim.advance(1 / 30)
        seen, sigma = observer.observe(camera, sim.link_poses(["cabinet"]))
        parts = {p.rsplit("/", 1)[-1]: T for p, T in seen.items()}
        rows.append((sim.time, parts, max(sigma.values())))
    return rows, local


def test_a_drawer_seen_moving_is_learned_as_a_prismatic_joint_closed_at_zero():
    rows, truth = observed_rows(Opening(DRAWER, 0.3, 1.0), 4.0)
    settings = LearnedModel(families=("fixed", "prismatic", "revolute", "screw"))
    assert settings.estimate(rows[:25]) is None  # fewer than 30 observations together
    assert settings.estimate(rows[:31]).waiting == "no part has moved yet"  # t = 1.03 s
    assert "still moving" in settings.estimate(rows[:40]).waiting  # t = 1.33 s: sliding
    found = settings.estimate(rows)
    assert found.waiting == ""
    families = {e["child"]: e["family"] for e in found.summary()}
    assert families == {"drawer": "prismatic", "door": "fixed"}
    model = Model()
    model.append("create world", Create("world", Frame()))
    model.change(learned_changes(found, "cabinet", part_shapes(CABINET)))
    joint = model.get("cabinet/joints/drawer")
    assert isinstance(joint, PrismaticJoint) and joint.limits.upper > 0.25
    assert len(model.get("cabinet/links/drawer").collisions) == 2  # shapes from the URDF
    learned, true = model.get("cabinet/links/drawer/pose"), truth.get("cabinet/links/drawer/pose")
    for q in (0.0, 0.3):  # σ = 2.5 cm per observation at 3.4 m
        got = km.subs(learned, {km.Position("cabinet/joints/drawer"): q}).to_numpy()
        want = km.subs(true, {km.Position(DRAWER): q}).to_numpy()
        assert np.linalg.norm(got[:3, 3] - want[:3, 3]) < 0.02, q


def test_local_objects_parse_and_fail_with_typed_errors(tmp_path):
    o = parse_local_object(f"{CABINET}=box@1,2,0.5")
    assert (o.prefix, o.x, o.y, o.yaw) == ("box", 1.0, 2.0, 0.5)
    assert parse_local_object(CABINET).prefix == "cabinet"
    for bad in (f"{CABINET}@1,2", f"{CABINET}@a,b,c", str(tmp_path / "none.urdf")):
        with pytest.raises(SimulationError):
            parse_local_object(bad)
    assert isinstance(SimulationError("x"), KineverseError)


def test_an_object_only_the_simulator_knows_is_learned_and_uploaded(served_world):
    session, writer = served_world
    robot = Model()
    robot.append("create world", Create("world", Frame()))
    load_urdf(robot, assets.urdf("testbot"), prefix="testbot")
    writer.submit([Append(t, op) for t, op in robot.operations])
    local = local_model([LocalObject(CABINET, "cabinet", 2.0, 0.0, np.pi)])
    sim = SimulatorNode(
        session, "test", robot="testbot", camera="base_link", realtime_factor=0.0,
        openings=[Opening(DRAWER, 0.25, 1.0)], local=local, alpha=0.005,
    )  # fmt: skip
    learner = LearnerNode(session, "test", shapes=CABINET)
    runner = threading.Thread(target=sim.run, kwargs={"duration": 8.0})
    runner.start()
    try:
        assert wait_for(lambda: learner.learned, timeout=60), learner.waiting
        assert not writer.model.has("cabinet/joints/drawer_joint")  # the truth stays hidden
        assert wait_for(lambda: writer.model.has("cabinet/joints/drawer"), timeout=10)
    finally:
        sim.stop()
        runner.join(timeout=30)
        learner.close()
        sim.close()
    [event] = [e for e in learner.events if e["event"] == "learned"]
    assert event["object"] == "cabinet" and 2.0 < event["stamp"] < 8.0
    assert {e["child"]: e["family"] for e in event["edges"]}["drawer"] == "prismatic"
    assert sim.rebuilds == []  # the local cabinet shadows the learned one: no second copy
    assert [str(o) for o in sim.passive] == ["cabinet"]
