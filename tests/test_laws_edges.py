"""Laws that failed at the edges (issue 17, 11): JSON round trips of folded custom nodes,
history reuse of −0.0, and path events for values re-applied unchanged."""

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kineverse.math as km
from kineverse.model import Append, Apply, Create, Model, Path, Remove, Set

x, y, w = km.Position("x"), km.Position("y"), km.Velocity("w")


def round_trip(e):
    return km.from_json(json.loads(json.dumps(km.to_json(e))))


def test_a_custom_node_folded_out_of_the_graph_does_not_break_identity():
    e = km.gradient(km.augment(x, {w: 1.0}) * y)[x.derivative()]
    back = round_trip(e)
    assert back.is_identical(e)
    assert km.to_json(e)["customs"] == []  # the folded node is not written


LEAVES = [
    lambda: x,
    lambda: y,
    lambda: km.augment(x, {w: 1.0}),
    lambda: km.augment(km.sin(y), {w: 2.0, km.Velocity("v"): x}),
    lambda: km.gt(x, y),
    lambda: km.as_expr(0.5),
]


def build(draw_ops, leaves):
    """An expression from leaves combined by a list of (op, i, j) steps."""
    stack = [leaf() for leaf in leaves]
    for op, i, j in draw_ops:
        a, b = stack[i % len(stack)], stack[j % len(stack)]
        if op == "add":
            stack.append(a + b)
        elif op == "mul":
            stack.append(a * b)
        elif op == "sin":
            stack.append(km.sin(a))
        elif op == "grad":
            g = km.gradient(a * b)
            stack.append(g.get(x.derivative(), km.as_expr(0.0)))
        else:
            stack.append(km.augment(a, {w: b}))
    return stack[-1]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from(range(len(LEAVES))), min_size=1, max_size=4),
    st.lists(
        st.tuples(
            st.sampled_from(["add", "mul", "sin", "grad", "augment"]),
            st.integers(0, 20),
            st.integers(0, 20),
        ),
        max_size=8,
    ),
)
def test_json_round_trips_are_identical_for_expressions_with_custom_nodes(leaf_ids, ops):
    e = build(ops, [LEAVES[i] for i in leaf_ids])
    back = round_trip(e)
    assert back.is_identical(e)
    assert km.to_json(back) == km.to_json(e)


# -- history reuse compares floats bitwise -------------------------------------------------------
def atan2_model(zero):
    m = Model()
    m.append("a", Set(Path("a"), zero))
    m.append("b", Apply(Path("b"), "atan2", (Path("a"), -1.0)))
    return m


def test_replacing_zero_by_negative_zero_reruns_its_readers_and_fires_events():
    m = atan2_model(0.0)
    assert m.get("b") == math.pi
    m.dispatch_events()
    calls = []
    m.on_path("a", calls.append)
    m.on_path("b", calls.append)
    m.dispatch_events()
    m.replace("a", Set(Path("a"), -0.0))
    assert m.stats.rerun_tags == ("a", "b")
    assert m.get("b") == -math.pi == m.replay().get("b")
    m.dispatch_events()
    assert len(calls) == 2


def test_an_equal_float_is_still_reused():
    m = atan2_model(0.0)
    m.replace("a", Set(Path("a"), 0.0))
    assert m.stats.rerun_tags == ("a",)


def test_nan_replaced_by_nan_is_reused_and_fires_nothing():
    m = atan2_model(float("nan"))
    m.dispatch_events()
    calls = []
    m.on_path("b", calls.append)
    m.replace("a", Set(Path("a"), float("nan")))
    assert m.stats.rerun_tags == ("a",)
    m.dispatch_events()
    assert calls == []


# -- events fire only for what really changed -----------------------------------------------------
def test_a_value_reapplied_unchanged_below_a_path_fires_no_event_for_it():
    m = Model()
    m.append("x", Set(Path("x"), 1))
    m.append("g", Create(Path("g"), {"k": 0}))
    m.append("h", Set(Path("g/h"), 5))
    m.dispatch_events()
    calls = {"g": [], "x": []}
    m.on_path("g", calls["g"].append)
    m.on_path("x", calls["x"].append)
    m.dispatch_events()
    m.replace("x", Set(Path("x"), 2))  # upstream: g and g/h are re-applied as they were
    assert m.stats.rerun_tags == ("x",)
    m.dispatch_events()
    assert calls == {"g": [], "x": [frozenset({Path("x")})]}


def test_a_value_really_changed_below_a_path_still_fires_for_it():
    m = Model()
    m.append("x", Set(Path("x"), 1))
    m.append("g", Create(Path("g"), {"k": 0}))
    m.append("h", Apply(Path("g/h"), "identity", (Path("x"),)))
    m.dispatch_events()
    calls = []
    m.on_path("g", calls.append)
    m.replace("x", Set(Path("x"), 2))
    m.dispatch_events()
    assert len(calls) == 1 and Path("g/h") in calls[0]


# -- kept states and in-place writes (history checkpoints) ---------------------------------------
NESTED = st.sampled_from(["g", "g/x", "g/y", "e", "e/x", "a"])
NESTED_OPS = st.one_of(
    st.builds(lambda p, v: Set(p, v), NESTED, st.integers(-2, 2)),
    st.builds(lambda p: Set(p, {}), NESTED),
    st.builds(lambda p: Create(p, {"x": 0}), NESTED),
    st.builds(lambda p, q: Apply(p, "identity", (Path(q),)), NESTED, NESTED),  # captures q
    st.builds(lambda p: Remove(p), NESTED),
)


@pytest.mark.parametrize("checkpoint", [2, 3, 256])
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_model_equals_its_replay_and_handed_out_data_never_changes(checkpoint, data):
    import copy

    from kineverse.errors import HistoryError
    from kineverse.model import Delete, InsertBefore, Replace, _history

    old, _history.CHECKPOINT = _history.CHECKPOINT, checkpoint
    try:
        m = Model()
        handed = []  # (data object, deep copy at the time)
        for i in range(data.draw(st.integers(1, 25))):
            tags = m.tags
            kind = data.draw(st.sampled_from(["append", "append", "before", "replace", "del"]))
            op = data.draw(NESTED_OPS)
            if kind == "append" or not tags:
                change = Append(f"t{i}", op)
            elif kind == "before":
                change = InsertBefore(data.draw(st.sampled_from(tags)), f"t{i}", op)
            elif kind == "replace":
                change = Replace(data.draw(st.sampled_from(tags)), op)
            else:
                change = Delete(data.draw(st.sampled_from(tags)))
            try:
                m.change([change])
            except HistoryError:
                continue
            assert m.data == m.replay().data
            _history.CHECKPOINT = 1  # every state kept: no write is ever made in place
            reference = m.replay().data
            _history.CHECKPOINT = checkpoint
            assert m.data == reference
            handed.append((m.data, copy.deepcopy(m.data)))
        for obj, snapshot in handed:
            assert obj == snapshot
    finally:
        _history.CHECKPOINT = old


def test_a_value_an_operation_read_is_not_changed_by_later_writes_of_the_same_batch():
    m = Model()
    m.change(
        [
            Append(t, op)
            for t, op in [
                ("g", Create(Path("g"), {"x": 0})),
                ("gx", Set(Path("g/x"), 1)),  # copies g: the batch may now write it in place
                ("e", Apply(Path("e"), "identity", (Path("g"),))),  # e is that very dict
                ("gy", Set(Path("g/y"), 2)),
            ]
        ]
    )
    assert m.get("e") == {"x": 1} and m.get("g") == {"x": 1, "y": 2}
