"""`prefix_document`: a saved model under a prefix renames every path, DoF symbol and tag,
so two copies of one saved robot live in one world with independent kinematics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import kineverse.math as km
from kineverse import assets
from kineverse.errors import HistoryError, PathError
from kineverse.kinematics import (
    ArticulatedObject,
    CollisionRules,
    Connect,
    DiffDriveJoint,
    Frame,
    Mimic,
    RevoluteJoint,
    RigidBody,
    SetCollisionRules,
    find_wheels,
    load_urdf,
)
from kineverse.model import Append, Apply, Create, Model, Path, SetConstraint, prefix_document


def _fetch_in_world() -> Model:
    model = Model()
    model.append("create world", Create("world", Frame()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # missing optional meshes
        fetch = load_urdf(model, assets.urdf("fetch"), prefix="fetch")
    wheels = find_wheels(model, fetch)
    base = DiffDriveJoint(
        "fetch/joints/base",
        "world",
        "fetch/links/base_link",
        wheel_radius=wheels.radius,
        wheel_separation=wheels.separation,
        wheel_joints=(str(wheels.left), str(wheels.right)),
    )
    model.change(
        [
            Append("create fetch/joints/base", Create("fetch/joints/base", base)),
            Append(
                "connect world fetch/links/base_link",
                Connect("fetch/joints/base", "world", "fetch/links/base_link"),
            ),
        ]
    )
    return model


def _both(saved: dict, prefix: str = "robot2") -> Model:
    """The saved model and its copy under ``prefix`` in one model (shared ops reused)."""
    world = Model.load(saved)
    have = set(world.tags)
    copy = Model.load(prefix_document(saved, prefix, keep=["world"]))
    world.change([Append(t, op) for t, op in copy.operations if t not in have])
    return world


def _renamed(symbol: km.Symbol, prefix: str = "robot2") -> km.Symbol:
    return km.Symbol.of(f"{prefix}/{symbol.dof}", symbol.order)


@pytest.fixture(scope="module")
def fetch_world() -> tuple[Model, Model]:
    original = _fetch_in_world()
    return original, _both(original.save())


def test_two_copies_of_a_saved_fetch_have_independent_forward_kinematics(fetch_world):
    original, world = fetch_world
    links = ["fetch/links/gripper_link", "fetch/links/head_camera_link", "fetch/links/base_link"]
    poses = [original.get(f"{link}/pose") for link in links]
    symbols = sorted(km.free_symbols(km.vstack(poses)), key=lambda s: s.name)
    reference = km.compile(km.vstack(poses), symbols)
    first = km.vstack([world.get(f"{link}/pose") for link in links])
    second = km.vstack([world.get(f"robot2/{link}/pose") for link in links])
    assert km.free_symbols(first) == set(symbols)
    assert km.free_symbols(second) == {_renamed(s) for s in symbols}
    both = km.compile(km.vstack([first, second]), [*symbols, *map(_renamed, symbols)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        q1, q2 = rng.uniform(-1.0, 1.0, (2, len(symbols)))
        out = np.asarray(both(np.concatenate([q1, q2])))
        half = out.shape[0] // 2
        np.testing.assert_allclose(out[:half], reference(q1), atol=1e-12)
        np.testing.assert_allclose(out[half:], reference(q2), atol=1e-12)


def test_the_copys_diff_drive_is_driven_by_its_own_wheels(fetch_world):
    _, world = fetch_world
    base = world.get("robot2/fetch/joints/base")
    assert base.wheel_joints == (
        "robot2/fetch/joints/l_wheel_joint",
        "robot2/fetch/joints/r_wheel_joint",
    )
    x = world.get("robot2/fetch/links/base_link/pose")[0, 3]
    keys = {s.name for s in km.gradient(x)}
    assert "robot2/fetch/joints/l_wheel_joint__velocity" in keys
    assert not any(k.startswith("fetch/") for k in keys)


def test_the_copys_limits_constrain_its_own_variables(fetch_world):
    original, world = fetch_world
    assert len(world.constraints) == 2 * len(original.constraints)
    for path, c in original.constraints.items():
        renamed = world.constraints[type(path)(("robot2", *path))]
        assert float(renamed.lower) == float(c.lower)
        assert float(renamed.upper) == float(c.upper)
        assert renamed.symbols == {_renamed(s) for s in c.symbols}
    q = km.Position("robot2/fetch/joints/shoulder_lift_joint")
    assert world.bounds(q) == original.bounds(km.Position("fetch/joints/shoulder_lift_joint"))


def test_the_copys_tags_name_its_paths_and_the_shared_world_is_reused(fetch_world):
    original, world = fetch_world
    tags = set(world.tags)
    assert "create world" in tags and "create robot2" in tags
    assert "connect world robot2/fetch/links/base_link" in tags
    for tag in original.tags:
        if tag != "create world":
            assert tag.replace("fetch/", "robot2/fetch/").replace(" fetch", " robot2/fetch") in tags
    assert len(world.tags) == 2 * len(original.tags)  # + create robot2 − the shared world


def test_mimic_joints_constraint_expressions_and_plain_tags_are_renamed():
    m = Model()
    m.append("create world", Create("world", Frame()))
    m.append("object", Create("arm", ArticulatedObject("arm", root="base")))
    for name in ("base", "a", "b"):
        m.append(f"link {name}", Create(f"arm/links/{name}", RigidBody()))
    a = RevoluteJoint("arm/joints/a", "arm/links/base", "arm/links/a", axis=(0, 0, 1))
    b = RevoluteJoint(
        "arm/joints/b", "arm/links/a", "arm/links/b", mimic=Mimic("arm/joints/a", 2.0, 0.1)
    )
    m.append("joint a", Create("arm/joints/a", a))
    m.append("joint b", Create("arm/joints/b", b))
    m.append("connect a", Connect("arm/joints/a", "arm/links/base", "arm/links/a"))
    m.append("connect b", Connect("arm/joints/b", "arm/links/a", "arm/links/b"))
    qa = km.Position("arm/joints/a")
    augmented = km.augment(qa, {km.Velocity("arm/wheel"): 2.0})
    m.append("limits", Create("limits", {}))
    m.append("sum limit", SetConstraint("limits/arm_sum", -1.0, 1.0, augmented + qa))
    copy = Model.load(prefix_document(m.save(), "fleet/r2", keep=["world"]))
    assert copy.tags[:2] == ["create fleet", "create fleet/r2"]
    assert "fleet/r2: joint a" in copy.tags and "fleet/r2: connect b" in copy.tags
    assert copy.get("fleet/r2/arm/joints/b").mimic.joint == "fleet/r2/arm/joints/a"
    pose = copy.get("fleet/r2/arm/links/b/pose")
    assert km.free_symbols(pose) == {km.Position("fleet/r2/arm/joints/a")}
    limit = copy.get("fleet/r2/limits/arm_sum")
    assert {s.name for s in km.gradient(limit.expr)} == {
        "fleet/r2/arm/joints/a__velocity",
        "fleet/r2/arm/wheel__velocity",
    }


def test_bad_prefixes_and_half_kept_operations_are_refused():
    m = Model()
    m.append("create shared", Create("shared", {}))
    m.append("create bot", Create("bot", {"x": 1.0}))
    with pytest.raises(PathError, match="non-empty path"):
        prefix_document(m.save(), "")
    with pytest.raises(PathError, match="lies under a kept path"):
        prefix_document(m.save(), "shared/r2", keep=["shared"])
    m.append("mirror", Apply("shared/x", "identity", (Path("bot/x"),)))
    with pytest.raises(HistoryError, match="'mirror' writes the kept path shared/x"):
        prefix_document(m.save(), "r2", keep=["shared"])
    assert Model.load(prefix_document(m.save(), "r2")).get("r2/shared/x") == 1.0


def test_collision_rules_move_with_their_object():
    m = Model()
    bot = load_urdf(m, assets.urdf("testbot"), prefix="bot")
    links = sorted(m.get(bot).links)[:2]
    m.append("collision rules bot", SetCollisionRules(bot, CollisionRules.of([links])))
    copy = Model.load(prefix_document(m.save(), "r2"))
    assert "collision rules r2/bot" in copy.tags
    assert copy.get("r2/bot.collision_rules").pairs() == {frozenset(links)}
