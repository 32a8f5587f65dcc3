import pytest

import kineverse.math as km
from kineverse.model import Model, Path, Remove, Set, SetConstraint


@pytest.fixture
def model():
    m = Model()
    with m.batch():
        m.append(
            "robot",
            Set("robot", {"links": {"base": {"pose": 1}, "arm": {"pose": 2}}, "joints": {}}),
        )
    m.dispatch_events()
    return m


def recorder(log, name):
    return lambda changed: log.append((name, changed))


def test_path_callbacks_fire_at_below_and_above_never_for_siblings(model):
    log = []
    model.on_path("robot/links/base", recorder(log, "base"))
    model.on_path("robot/links", recorder(log, "links"))
    model.on_path("robot/links/arm", recorder(log, "arm"))
    model.on_path("robot/links/base/pose/deep", recorder(log, "deeper"))
    model.append("move base", Set("robot/links/base/pose", 5))
    assert log == []  # batched until dispatch
    model.dispatch_events()
    names = sorted(n for n, _ in log)
    assert names == ["base", "deeper", "links"]  # arm is a sibling
    assert dict(log)["base"] == frozenset({Path("robot/links/base/pose")})


def test_each_callback_fires_at_most_once_per_dispatch(model):
    log = []
    model.on_path("robot", recorder(log, "robot"))
    model.append("a", Set("robot/links/base/pose", 5))
    model.append("b", Set("robot/links/arm/pose", 6))
    model.append("c", Set("robot/joints", {"j": 1}))
    assert model.dispatch_events() == 1
    assert len(log) == 1 and len(log[0][1]) == 3
    assert model.dispatch_events() == 0  # nothing new


def test_change_below_a_registered_path_without_registered_children(model):
    log = []
    model.on_path("robot/joints", recorder(log, "joints"))
    model.append("add joint", Set("robot/joints/elbow", {"type": "revolute"}))
    model.append("set type", Set("robot/joints/elbow/type", "prismatic"))
    model.dispatch_events()  # the original crashed here with a KeyError
    assert [n for n, _ in log] == ["joints"]


def test_replacing_an_ancestor_notifies_descendant_registrations(model):
    log = []
    model.on_path("robot/links/base/pose", recorder(log, "pose"))
    model.replace("robot", Set("robot", {"links": {}, "joints": {}}))
    model.dispatch_events()
    assert [n for n, _ in log] == ["pose"]


def test_removal_and_unchanged_values(model):
    log = []
    model.on_path("robot/links/arm", recorder(log, "arm"))
    model.append("same", Set("robot/links/arm/pose", 2))  # equal int: no change
    model.dispatch_events()
    assert log == []
    model.append("drop arm", Remove("robot/links/arm"))
    model.dispatch_events()
    assert [n for n, _ in log] == ["arm"]


def test_registering_and_removing_during_dispatch_is_safe(model):
    log = []
    handles = {}

    def first(changed):
        log.append("first")
        handles["second"].remove()  # removed before it was called: not called
        handles["late"] = model.on_path("robot", lambda c: log.append("late"))

    handles["first"] = model.on_path("robot", first)
    handles["second"] = model.on_path("robot", lambda c: log.append("second"))
    model.append("x", Set("robot/joints", {}))
    model.dispatch_events()
    assert log == ["first"]
    handles["first"].remove()
    handles["first"].remove()  # idempotent
    model.append("y", Set("robot/joints", {"k": 1}))
    model.dispatch_events()
    assert log == ["first", "late"]


def test_constraint_callbacks_receive_the_constraints_of_their_symbols():
    q, p = km.Position("q"), km.Position("p")
    m = Model()
    m.append("limits", Set("limits", {}))
    seen = []
    m.on_constraints([q], seen.append)
    m.append("q limit", SetConstraint("limits/q", -1.0, 1.0, q))
    m.append("p limit", SetConstraint("limits/p", -2.0, 2.0, p))
    m.dispatch_events()
    assert len(seen) == 1 and list(seen[0]) == [Path("limits/q")]
    m.remove("q limit")
    m.dispatch_events()
    assert seen[-1] == {}


def test_operation_callbacks_match_tag_patterns():
    m = Model()
    events = []
    m.on_operations("create robot/*", events.extend)
    m.append("create robot/base", Set("base", 1))
    m.append("create world", Set("world", 1))
    m.replace("create robot/base", Set("base", 2))
    m.dispatch_events()
    assert [(e.kind, e.tag) for e in events] == [
        ("added", "create robot/base"),
        ("replaced", "create robot/base"),
    ]
    m.remove("create robot/base")
    m.dispatch_events()
    assert [(e.kind, e.tag) for e in events][-1] == ("removed", "create robot/base")
