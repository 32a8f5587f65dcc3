"""Collision rules: generated like MoveIt's setup assistant, stored as model data (history,
saves), defaults, honoured by the scene's queries, typed errors for bad rules."""

import warnings

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import GeometryError, HistoryError
from kineverse.geometry import CollisionScene, collision_rules
from kineverse.kinematics import (
    CollisionRules,
    SetCollisionRules,
    collision_rules_path,
    load_urdf,
)
from kineverse.model import Model, Set
from robots import URDFS


def pr2_in_kitchen() -> Model:
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, URDFS["kitchen"], prefix="kitchen", copy_visuals_to_collisions=True)
        load_urdf(m, URDFS["pr2"], prefix="pr2")
    m.insert_after(
        "create pr2/links/base_footprint",
        "place pr2",
        Set("pr2/links/base_footprint/pose", km.translation(0.55, 0.8, 0)),
    )
    return m


@pytest.fixture(scope="module")
def model():
    return pr2_in_kitchen()


@pytest.fixture(scope="module")
def rules(model):
    return collision_rules(model, "pr2", samples=300)


def pair_set(found):
    return {frozenset((str(c.body_a), str(c.body_b))) for c in found}


def random_state(scene, seed):
    return np.random.default_rng(seed).uniform(-0.5, 0.5, len(scene.symbols))


def test_generated_rules_give_the_setup_assistants_reasons(model, rules):
    counts = rules.counts()
    assert counts["adjacent"] >= 25 and counts["never"] > 100 and counts["default"] > 0
    pr2 = model.get("pr2")
    for a, b, _ in rules.disabled:
        assert a < b and a in pr2.links and b in pr2.links
    adjacent = {frozenset((a, b)) for a, b, r in rules.disabled if r == "adjacent"}
    # a joint connects them: a link and its parent (or nearest ancestor with geometry)
    checked = 0
    for name, link in pr2.links.items():
        parent = link.parent
        while parent is not None and not model.get(parent).collisions:
            parent = model.get(parent).parent
        if link.collisions and parent is not None:
            assert frozenset((name, parent[-1])) in adjacent
            checked += 1
    assert checked == counts["adjacent"]
    # pairs in collision in the default pose really collide there
    scene = CollisionScene(model, "pr2")
    scene.update({})
    for a, b, reason in rules.disabled:
        if reason == "default":
            assert scene.closest_points(f"pr2/links/{a}", f"pr2/links/{b}").distance <= 1e-9


def test_never_colliding_pairs_rarely_collide_in_fresh_random_configurations(model, rules):
    """ "Never" is a sampling statement (as in MoveIt): over fresh samples only a few of
    those pairs may collide; more samples make it rarer."""
    scene = CollisionScene(model, "pr2")
    never = [(a, b) for a, b, r in rules.disabled if r == "never"]
    bounds = np.array([model.bounds(s) for s in scene.symbols])
    lo = np.where(np.isfinite(bounds[:, 0]), bounds[:, 0], -np.pi)
    hi = np.where(np.isfinite(bounds[:, 1]), bounds[:, 1], np.pi)
    rng = np.random.default_rng(99)  # not the generator's samples
    seen = set()
    for _ in range(50):
        scene.update(rng.uniform(lo, hi))
        seen |= pair_set(scene.pairs_within(0.0, ignore_rules=True))
    wrong = [p for p in never if frozenset((f"pr2/links/{p[0]}", f"pr2/links/{p[1]}")) in seen]
    assert len(wrong) <= 0.02 * len(never)


def test_rules_are_model_data_through_history_and_saves(rules):
    m = Model()
    load_urdf(m, URDFS["pr2"], prefix="pr2")
    m.append("collision rules pr2", SetCollisionRules("pr2", rules))
    assert m.get(collision_rules_path("pr2")) == rules
    loaded = Model.load(m.save())
    assert loaded.get("pr2.collision_rules") == rules
    assert loaded.replay().get("pr2.collision_rules") == rules
    scene = CollisionScene(loaded)
    scene.update(random_state(scene, 1))
    found = pair_set(scene.pairs_within(0.3, between=("pr2", "pr2")))
    for a, b, _ in rules.disabled:
        assert frozenset((f"pr2/links/{a}", f"pr2/links/{b}")) not in found
    # replacing the rules reaches a live scene through the model's events
    m2 = loaded
    before = len(scene.candidates(0.3))
    m2.replace("collision rules pr2", SetCollisionRules("pr2", CollisionRules()))
    m2.dispatch_events()
    assert len(scene.candidates(0.3)) > before


def test_default_rules_skip_rigid_pairs_and_the_static_environment(model):
    scene = CollisionScene(model)
    scene.update(random_state(scene, 2))
    kitchen = [b for b in scene.bodies if str(b).startswith("kitchen/")]
    assert scene.rules_skip(kitchen[0], kitchen[1])  # an environment: no self checks
    # rigidly attached links of the robot (a fixed joint between them)
    assert scene.rules_skip("pr2/links/r_upper_arm_roll_link", "pr2/links/r_upper_arm_link")
    # links a joint moves relative to each other are checked
    assert not scene.rules_skip("pr2/links/r_gripper_palm_link", "pr2/links/l_gripper_palm_link")
    assert not scene.rules_skip("pr2/links/base_link", kitchen[0])
    found = pair_set(scene.pairs_within(0.3))
    everything = pair_set(scene.pairs_within(0.3, ignore_rules=True))
    assert found < everything
    kitchen_self = {p for p in everything if all(b.startswith("kitchen/") for b in p)}
    assert len(kitchen_self) > 100 and not kitchen_self & found
    # the rules only leave pairs out: what is left equals the unfiltered answer
    assert found == {p for p in everything if not scene.rules_skip(*sorted(p))}
    near = scene.closest_to("pr2/links/r_gripper_palm_link", 0.3, ignore_rules=True)
    kept = scene.closest_to("pr2/links/r_gripper_palm_link", 0.3)
    assert pair_set(kept) <= pair_set(near)
    assert set(scene.candidates(0.3)) <= set(scene.candidates(0.3, ignore_rules=True))
    palm = "pr2/links/r_gripper_palm_link"
    assert pair_set(scene.pairs_within(0.3, bodies=[palm])) == {p for p in found if palm in p}


def test_a_stored_environment_flag_overrides_the_guess(model):
    m = pr2_in_kitchen()
    scene = CollisionScene(m)
    a, b = "kitchen/links/sink_area", "kitchen/links/sink_area_left_upper_drawer_main"
    assert scene.rules_skip(a, b)
    m.append("kitchen rules", SetCollisionRules("kitchen", CollisionRules(environment=False)))
    m.dispatch_events()
    assert not scene.rules_skip(a, b)


def test_a_rule_naming_a_missing_link_is_a_typed_error_and_the_scene_stays(model):
    m = pr2_in_kitchen()
    scene = CollisionScene(m, "pr2")
    with pytest.raises(HistoryError) as info:
        m.append("bad", SetCollisionRules("pr2", CollisionRules.of([("base_link", "nope")])))
    assert isinstance(info.value.cause, GeometryError) and "'nope'" in str(info.value)
    assert not m.has("pr2.collision_rules") and "bad" not in m.tags
    with pytest.raises(HistoryError, match="not an articulated object"):
        m.append("bad", SetCollisionRules("pr2/links", CollisionRules()))
    with pytest.raises(GeometryError, match="unknown reason"):
        CollisionRules((("a", "b", "because"),))
    with pytest.raises(GeometryError, match="not an articulated object"):
        collision_rules(m, "pr2/links/base_link")
    # rules written around the operation: the scene ignores what it cannot apply
    m.append("raw", Set("pr2.collision_rules", CollisionRules.of([("base_link", "ghost")])))
    m.dispatch_events()
    scene.update(random_state(scene, 3))
    assert scene.pairs_within(0.1)
    assert "ghost" in scene.errors[collision_rules_path("pr2")]
