import json
from dataclasses import dataclass

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import HistoryError, SerializationError
from kineverse.model import (
    Apply,
    Constraint,
    Model,
    Path,
    Registry,
    RemoveConstraint,
    Set,
    SetConstraint,
)

q, v = km.Position("arm/q"), km.Velocity("arm/q")
other = km.Position("other")


@pytest.fixture
def model():
    m = Model()
    m.append("arm", Set("arm", {"limits": {}, "q": q, "offset": 0.5}))
    m.append("pos limit", SetConstraint("arm/limits/position", -1.0, 2.0, Path("arm/q")))
    m.append("tight", SetConstraint("arm/limits/tight", -0.5, 3.0, q))
    m.append("vel limit", SetConstraint("arm/limits/velocity", -0.7, 0.7, v))
    m.append("coupled", SetConstraint("arm/limits/coupled", 0.0, 1.0, q + other))
    return m


def test_constraints_are_indexed_by_every_symbol_they_mention(model):
    assert set(model.constraints) == {
        Path(f"arm/limits/{n}") for n in ("position", "tight", "velocity", "coupled")
    }
    assert set(model.constraints_affecting([other])) == {Path("arm/limits/coupled")}
    assert set(model.constraints_affecting([q])) == {
        Path("arm/limits/position"),
        Path("arm/limits/tight"),
        Path("arm/limits/coupled"),
    }
    lower_bound_symbol = Constraint(other, 1.0, 2.0)
    assert lower_bound_symbol.symbols == {other}


def test_constant_bounds_are_the_intersection(model):
    assert model.bounds(q) == (-0.5, 2.0)
    assert model.bounds(v) == (-0.7, 0.7)
    assert model.bounds(other) == (-np.inf, np.inf)  # only appears in a sum


def test_removing_and_replacing_constraints_updates_the_index(model):
    model.append("drop tight", RemoveConstraint("arm/limits/tight"))
    assert model.bounds(q) == (-1.0, 2.0)
    model.replace("pos limit", SetConstraint("arm/limits/position", -0.1, 0.1, q))
    assert model.bounds(q) == (-0.1, 0.1)
    with pytest.raises(HistoryError, match="there is none"):
        model.append("drop again", RemoveConstraint("arm/limits/tight"))


def test_save_and_load_reproduce_the_model(model):
    model.append("shifted", Apply("arm/shifted", "add", (Path("arm/q"), Path("arm/offset"))))
    doc = json.loads(json.dumps(model.save()))
    back = Model.load(doc)
    assert back.tags == model.tags
    assert back["arm/shifted"].is_identical(model["arm/shifted"])
    assert set(back.constraints) == set(model.constraints)
    assert back.bounds(q) == model.bounds(q)
    assert back.save() == model.save()


def test_saving_only_what_a_path_depends_on(model):
    model.append("unrelated", Set("world", {"x": 1}))
    model.append("shifted", Apply("arm/shifted", "add", (Path("arm/q"), Path("arm/offset"))))
    part = model.save(paths=["arm/shifted"])
    tags = [op["tag"] for op in part["operations"]]
    assert "unrelated" not in tags and tags[0] == "arm" and tags[-1] == "shifted"
    back = Model.load(part)
    assert back["arm/shifted"].is_identical(model["arm/shifted"])


@dataclass(frozen=True)
class Marker:
    name: str
    where: tuple


def test_snapshot_round_trips_registered_types_and_expressions(model):
    registry = Registry()
    registry.add_type(Constraint)
    registry.add_type(Marker)
    m = Model(registry=registry)
    m.append("tag", Set("marker", Marker("m", (1.0, float("inf"), Path("a/b")))))
    m.append("expr", Set("e", {"pose": km.rotation_z(q), "$odd": [np.eye(2)], 3: "int key"}))
    assert m.paths("e") == [Path("e/pose")]  # keys that are no path parts are not addressable
    snap = json.loads(json.dumps(m.snapshot()))
    assert snap["model_version"] == m.version
    data = Model.read_snapshot(snap, registry=registry)
    assert data["marker"] == m["marker"]
    assert data["e"]["pose"].is_identical(km.rotation_z(q))
    np.testing.assert_array_equal(data["e"]["$odd"][0], np.eye(2))
    assert data["e"][3] == "int key"
    sub = Model.read_snapshot(m.snapshot("marker/where"), registry=registry)
    assert sub == (1.0, float("inf"), Path("a/b"))


def test_unregistered_types_do_not_serialize_or_load():
    m = Model(registry=Registry())

    @dataclass(frozen=True)
    class Secret:
        x: int

    m.append("s", Set("s", Secret(1)))
    with pytest.raises(SerializationError, match="cannot serialize a Secret"):
        m.snapshot()
    doc = Model().save()
    doc["operations"] = [{"tag": "evil", "type": "os.system", "params": {"cmd": "true"}}]
    with pytest.raises(SerializationError, match=r"unknown operation type 'os\.system'"):
        Model.load(doc)


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d.update(format="nope"), "not a 'kineverse.model'"),
        (lambda d: d.update(version=9), "version 9"),
        (lambda d: d.update(operations={}), "must be a list"),
        (lambda d: d["operations"].append({"tag": "x"}), "needs 'tag', 'type' and 'params'"),
        (
            lambda d: d["operations"].append({"tag": "x", "type": "Set", "params": {"p": 1}}),
            r"operations\[1\] \(Set\)",
        ),
        (
            lambda d: d["operations"][0]["params"].update(value={"$type": "Nope", "fields": {}}),
            "unknown data type 'Nope'",
        ),
    ],
)
def test_malformed_model_documents_are_rejected(mutate, match):
    m = Model()
    m.append("a", Set("a", 1))
    doc = json.loads(json.dumps(m.save()))
    mutate(doc)
    with pytest.raises(SerializationError, match=match):
        Model.load(doc)
