import json

import numpy as np
import pytest

import kineverse.math as km
from helpers import evaluate
from kineverse.demos.diffdrive import diff_drive_base
from kineverse.errors import SerializationError


def chain_pose(n):
    qs = [km.Position(f"serial/q{i}") for i in range(n)]
    t = np.eye(4)
    for i, q in enumerate(qs):
        t = (
            t
            @ km.translation(0.1, 0.02, 0.05)
            @ km.rpy(0.1 * i, 0.0, 0.2)
            @ (km.rotation_z(q) if i % 2 else km.rotation_x(q))
        )
    return t, qs


def round_trip(tree):
    return km.from_json(json.loads(json.dumps(km.to_json(tree))))


def test_chain_pose_reads_back_identical():
    t, qs = chain_pose(12)
    back = round_trip(t)
    assert back.is_identical(t)
    vals = {q: 0.1 * i for i, q in enumerate(qs)}
    np.testing.assert_allclose(evaluate(back, vals), evaluate(t, vals), atol=0)


def test_size_grows_linearly_with_the_number_of_joints():
    sizes = {n: len(json.dumps(km.to_json(chain_pose(n)[0]))) for n in (15, 30, 60)}
    per_joint_a = (sizes[30] - sizes[15]) / 15
    per_joint_b = (sizes[60] - sizes[30]) / 30
    assert per_joint_b == pytest.approx(per_joint_a, rel=0.1)
    assert per_joint_b < 3000  # bytes: a few hundred shared nodes per joint, no blow-up


def test_structures_of_expressions_round_trip():
    a, b = km.Position("a"), km.Velocity("b")
    tree = {
        "scalar": a * b,
        "list": [a, km.sin(b)],
        "empty": [],
        "matrix": km.matrix([[a, 1.0], [float("inf"), -b]]),
    }
    back = round_trip(tree)
    assert set(back) == set(tree)
    assert back["scalar"].is_identical(tree["scalar"])
    assert back["list"][1].is_identical(tree["list"][1])
    assert back["empty"] == []
    assert back["matrix"].shape == (2, 2)
    assert back["matrix"].is_identical(tree["matrix"])


def test_augmented_gradients_survive_a_round_trip():
    base = diff_drive_base("rt")
    p = (base.motion() @ km.point3(0.2, 0.1, 0.0))[0]
    back = round_trip({"p": p, "grad": {k.name: v for k, v in km.gradient(p).items()}})
    vals = {s: 0.3 for s in base.dofs()}
    for key, entry in km.gradient(p).items():
        np.testing.assert_allclose(
            evaluate(km.gradient(back["p"])[key], vals), evaluate(entry, vals), atol=1e-14
        )
    grad = km.gradient_from_json(km.to_json({k.name: v for k, v in km.gradient(p).items()}))
    assert set(grad) == set(km.gradient(p))


def test_logic_overrides_survive_a_round_trip():
    x, y = km.Position("x"), km.Position("y")
    e = km.logic_and(km.gt(x, 0.5), km.gt(y, 0.1))
    back = round_trip(e)
    g = km.gradient(back)
    assert set(g) == {km.Velocity("x"), km.Velocity("y")}
    assert evaluate(g[km.Velocity("x")], {x: 0.0, y: 0.0})[0, 0] == 1.0


def test_shared_custom_nodes_stay_shared():
    w = km.Velocity("w")
    u = km.augment(km.Position("x"), {w: 2.0})
    doc = km.to_json([u * 2, u * 3])
    assert len(doc["customs"]) == 1


GOOD = km.to_json(km.sin(km.Position("a")) + 1.0)


def broken(**changes):
    doc = json.loads(json.dumps(GOOD))
    for path, value in changes.items():
        target = doc
        keys = path.split(".")
        for k in keys[:-1]:
            target = target[int(k) if k.isdigit() else k]
        last = keys[-1]
        target[int(last) if last.isdigit() else last] = value
    return doc


@pytest.mark.parametrize(
    "doc,match",
    [
        ([], "JSON object"),
        (broken(format="other"), "format"),
        (broken(version=99), "version 99"),
        (broken(nodes="x"), "'nodes' must be a list"),
        (broken(**{"nodes.0": ["sym", "nope"]}), r"nodes\[0\].*not a typed symbol"),
        (broken(**{"nodes.1": ["frobnicate", 0]}), r"nodes\[1\].*unknown operation"),
        (broken(**{"nodes.1": ["sin", 5]}), r"nodes\[1\].*not an index"),
        (broken(**{"nodes.1": ["add", 0]}), r"nodes\[1\].*takes 2"),
        (broken(**{"nodes.1": ["const", "many"]}), r"nodes\[1\].*constant"),
        (broken(**{"exprs.0.data": [0, 1]}), r"exprs\[0\].*2 elements"),
        (broken(**{"exprs.0.shape": [1]}), r"exprs\[0\].*shape"),
        (broken(root=7), "root.*not an index"),
        (broken(customs=[{"value": 0, "base": None, "entries": [["bad", 0]]}]), "customs"),
    ],
)
def test_malformed_documents_raise_a_typed_error_naming_the_fault(doc, match):
    with pytest.raises(SerializationError, match=match):
        km.from_json(doc)


def test_custom_cycles_are_rejected():
    w = km.Velocity("w")
    doc = km.to_json(km.augment(km.Position("x"), {w: 2.0}))
    doc["customs"][0]["value"] = doc["root"]  # the node's value is the node itself
    with pytest.raises(SerializationError, match="cycle"):
        km.from_json(doc)
