"""Fuzzing every server request type over a real Zenoh session: schema-shaped nonsense,
mutations of valid requests (values, tags, expression tables, ``$`` tags, ids, expect),
flipped and cut bytes. Each reply is the project's typed error or a success; on error
the model is unchanged; on success it equals a replay of its sequence; nothing the data
names is imported or run (an audit hook watches). ``--fuzz-long`` tries many more."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import kineverse.math as km
from audit import NAMES, watch
from kineverse.errors import KineverseError
from kineverse.model import (
    DEFAULT_REGISTRY,
    Append,
    Apply,
    Create,
    Delete,
    InsertAfter,
    InsertBefore,
    Model,
    Path,
    Remove,
    Replace,
    Set,
    SetConstraint,
)
from kineverse.network import encode_changes
from test_network import raw_query, serving

_watch = watch  # the shared audit hook's record (tests/audit.py)


def _typed_errors():
    names, todo = {"ConflictError"}, [KineverseError]
    while todo:
        cls = todo.pop()
        names.add(cls.__name__)
        todo.extend(cls.__subclasses__())
    return names


TYPED = _typed_errors()
COUNTS: dict[str, dict[str, int]] = {}


@pytest.fixture(scope="module")
def world():
    q = km.Position("robot/q")
    changes = [
        Append("base", Set("robot", {"q": 0.5, "name": "r", "list": [1, 2, 3]})),
        Append("limit", SetConstraint("robot/limit", -1.0, 1.0, q)),
        Append("pose", Set("robot/pose", km.sin(q) * 2.0)),
        Append("sum", Apply("robot/sum", "add", (Path("robot/q"), 1.0))),
    ]
    with serving("fuzz", changes) as served:
        yield served
    if COUNTS:
        print("\nfuzz counts:", json.dumps(COUNTS))


json_leaf = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False)
    | st.text(max_size=6)
    | st.sampled_from([*NAMES, "$expr", "$path", "$type", "$array", "robot/q", ""])
)
json_values = st.recursive(
    json_leaf,
    lambda c: (
        st.lists(c, max_size=4)
        | st.dictionaries(
            st.text(max_size=6) | st.sampled_from(["$expr", "$path", "$type", "fields"]),
            c,
            max_size=4,
        )
    ),
    max_leaves=16,
)
tags = st.sampled_from(["base", "limit", "pose", "sum", "new", ""]) | st.text(max_size=4)
paths = st.sampled_from(
    ["robot", "robot/q", "robot/list/1", "robot/list/x", "a/b", "", "robot/sum"]
)
values = (
    json_values | paths.map(lambda p: {"$path": p}) | st.integers(0, 3).map(lambda i: {"$expr": i})
)
params = st.fixed_dictionaries(
    {},
    optional={
        "path": paths.map(lambda p: {"$path": p}) | json_values,
        "out": paths.map(lambda p: {"$path": p}),
        "value": values,
        "fn": st.sampled_from(["add", "pow", "sin", "truediv", "matmul", *NAMES]),
        "args": st.lists(values, max_size=3),
        "lower": values,
        "upper": values,
        "expr": values,
    },
)
ops = st.fixed_dictionaries(
    {
        "type": st.sampled_from(["Set", "Create", "Remove", "Apply", "SetConstraint", *NAMES]),
        "params": params,
    }
)
change = st.fixed_dictionaries(
    {
        "kind": st.sampled_from(["append", "insert_before", "insert_after", "replace", "remove"]),
        "tag": tags,
    },
    optional={"ref": tags, "op": ops | json_values},
)
expr_tables = (
    st.none()
    | json_values
    | st.builds(
        lambda nodes: {"format": "kineverse.expr", "version": 1, "nodes": nodes, "roots": [0]},
        st.lists(json_values, max_size=4),
    )
)
change_requests = st.fixed_dictionaries(
    {"changes": st.lists(change, max_size=3)},
    optional={
        "id": st.text(max_size=8) | json_leaf,
        "expect": st.fixed_dictionaries(
            {"version": st.integers(0, 20) | json_leaf},
            optional={"paths": st.lists(paths, max_size=2)},
        )
        | json_values,
        "exprs": expr_tables,
        "extra": json_values,
    },
)
symbol_lists = st.lists(
    st.sampled_from(["robot/q__position", "x", "a__velocity", ""]) | st.text(max_size=5),
    max_size=3,
)
read_requests = {
    "snapshot": st.fixed_dictionaries({}, optional={"root": paths | json_leaf}),
    "paths": st.fixed_dictionaries({}, optional={"root": paths | json_leaf, "depth": json_leaf}),
    "constraints": st.fixed_dictionaries({}, optional={"symbols": symbol_lists | json_leaf}),
    "history": st.fixed_dictionaries(
        {}, optional={"paths": st.lists(paths, max_size=3) | json_leaf}
    ),
}


VALID_READS = {
    "snapshot": {"root": "robot"},
    "paths": {"root": "robot", "depth": 1},
    "constraints": {"symbols": ["robot/q__position"]},
    "history": {"paths": ["robot/sum"]},
}


def valid_request():
    q = km.Position("robot/q")
    return encode_changes(
        [
            Append("fresh", Set("robot/fresh", km.cos(q) + 1.0)),
            Append("fresh2", Apply("robot/fresh2", "mul", (Path("robot/q"), 3.0))),
        ],
        DEFAULT_REGISTRY,
    )


def mutate(text: str, data) -> bytes:
    raw = bytearray(text.encode())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        how = data.draw(st.sampled_from(["flip", "cut", "dup", "byte"]))
        if how == "flip":
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        elif how == "cut":
            del raw[i:]
            if not raw:
                break
        elif how == "dup":
            raw[i:i] = raw[i : i + data.draw(st.integers(1, 8))]
        else:
            raw[i] = data.draw(st.sampled_from(b'{}[]",:0-e\\\xff'))
    return bytes(raw)


def ask(cs, key, payload):
    return raw_query(cs, key, payload, timeout=10.0)


def check(server, answer, before, kind):
    counts = COUNTS.setdefault(kind, {"tried": 0, "ok": 0, "error": 0})
    counts["tried"] += 1
    assert not _watch["seen"], _watch["seen"]
    if answer["ok"]:
        counts["ok"] += 1
        return True
    counts["error"] += 1
    assert answer["error"]["type"] in TYPED, answer["error"]
    assert answer["error"]["message"]
    assert server.model.operations == before[0] and server.model.data is before[1]
    assert server.model.version == before[2]
    return False


def run(fuzz_examples, strategy, body, ci=120, many=3000):
    @settings(
        max_examples=fuzz_examples(ci, many),
        deadline=None,
        suppress_health_check=list(HealthCheck),
        database=None,
    )
    @given(strategy)
    def inner(example):
        _watch["on"] = True
        try:
            body(example)
        finally:
            _watch["on"] = False

    inner()


def state(server):
    return server.model.operations, server.model.data, server.model.version


def test_fuzzed_change_requests_get_typed_errors_or_apply_consistently(world, fuzz_examples):
    server, cs, _ = world

    def body(request):
        before = state(server)
        doc = {"v": 2, **request}  # "extra", if drawn, is an unknown key: rejected
        answer = ask(cs, server.keys.change, json.dumps(doc))
        if check(server, answer, before, "change") and server.model.version != before[2]:
            assert server.model.replay().paths() == server.model.paths()

    run(fuzz_examples, change_requests, body)


def test_mutated_valid_change_requests_get_typed_errors_or_apply(world, fuzz_examples):
    server, cs, client = world
    text = json.dumps(valid_request())

    def body(data):
        before = state(server)
        answer = ask(cs, server.keys.change, mutate(text, data))
        if check(server, answer, before, "change-mutated") and server.model.version != before[2]:
            assert server.model.replay().paths() == server.model.paths()
            new = [t for t in server.model.tags if t not in dict(before[0])]
            client.submit([Delete(t) for t in reversed(new)])  # the next mutant starts clean

    run(fuzz_examples, st.data(), body)


@pytest.mark.parametrize("name", sorted(read_requests))
def test_fuzzed_read_requests_get_typed_errors_or_answers(world, fuzz_examples, name):
    server, cs, _ = world
    key = getattr(server.keys, name)

    def body(request):
        before = state(server)
        answer = ask(cs, key, json.dumps({"v": 2, **request}))
        if check(server, answer, before, name):
            assert answer["version"] == before[2]

    run(fuzz_examples, read_requests[name], body, ci=60, many=1500)


@pytest.mark.parametrize("name", sorted(read_requests))
def test_mutated_read_requests_get_typed_errors_or_answers(world, fuzz_examples, name):
    server, cs, _ = world
    key = getattr(server.keys, name)
    text = json.dumps({"v": 2, **VALID_READS[name]})

    def body(data):
        before = state(server)
        check(server, ask(cs, key, mutate(text, data)), before, f"{name}-mutated")

    run(fuzz_examples, st.data(), body, ci=30, many=800)


numbers = (
    st.integers(-(2**62), 2**62)
    | st.sampled_from([0, 1, -1, -8, 7, 10**7, 64, 0.5, -0.0, 1e308, -1e-300])
    | st.floats(allow_nan=False, allow_infinity=False)
)
FUNCTIONS = ["add", "sub", "mul", "truediv", "pow", "neg", "sin", "log", "sqrt", "atan2", "exp"]


def semantic_batch(data, model):
    """A batch of well-formed changes against the model as it is now: operations that
    may fail when they run (log(-1), pow(-8, 0.5), 10**7 ** 64, reads of nothing), refer
    to existing or missing tags and paths, or produce values that cannot be sent. (What
    is drawn does not depend on the model: indices pick its tags and paths.)"""
    tags = model.tags or ["base"]
    known = [*[str(p) for p in model.paths()][:50], "n/a", "robot/new", "fresh"]
    path = st.integers(0, 1000).map(lambda i: known[i % len(known)])
    old_tag = st.integers(0, 1000).map(lambda i: tags[i % len(tags)])
    q = km.Position("robot/q")
    value = numbers | st.text(max_size=4) | st.lists(numbers, max_size=3) | st.just(km.sin(q))
    arg = numbers | path.map(Path)
    op = st.one_of(
        st.builds(Set, path, value),
        st.builds(Create, path, value),
        st.builds(Remove, path),
        st.builds(
            lambda out, fn, args: Apply(out, fn, tuple(args)),
            path,
            st.sampled_from(FUNCTIONS),
            st.lists(arg, min_size=1, max_size=2),
        ),
        st.builds(SetConstraint, path, numbers, numbers, st.just(q) | numbers),
    )
    new_tag = st.text("abcxyz", min_size=1, max_size=3)
    change = st.one_of(
        st.builds(Append, new_tag, op),
        st.builds(Replace, old_tag, op),
        st.builds(Delete, old_tag),
        st.builds(InsertBefore, old_tag, new_tag, op),
        st.builds(InsertAfter, old_tag, new_tag, op),
    )
    return data.draw(st.lists(change, min_size=1, max_size=3))


def test_fuzzed_well_formed_batches_apply_atomically_or_change_nothing(world, fuzz_examples):
    server, cs, _ = world

    def body(data):
        before = state(server)
        try:
            request = encode_changes(semantic_batch(data, server.model), DEFAULT_REGISTRY)
            text = json.dumps(request, allow_nan=False)
        except (KineverseError, ValueError):
            return  # not even sendable by a client (e.g. a complex number)
        answer = ask(cs, server.keys.change, text)
        if check(server, answer, before, "change-well-formed") and answer["changed"]:
            assert server.model.replay().paths() == server.model.paths()
            Model.read_snapshot(server.model.snapshot())  # a late joiner can decode it

    run(fuzz_examples, st.data(), body, ci=150, many=3000)


def test_the_fuzzed_server_still_serves_and_replays(world):
    server, _, client = world
    version = client.submit([Append("after fuzz", Set("c", 3))])
    assert version == server.model.version and client.get("c") == 3
    assert server.model.replay().paths() == server.model.paths()


def test_writing_a_member_its_object_refuses_is_a_typed_error(world):
    """Found by the well-formed-batch fuzzer: a string written at a constraint's bound
    raised a raw ValueError from the Constraint's validation."""
    server, cs, _ = world
    before = state(server)
    q = km.Position("own")
    batch = [
        Append("own", SetConstraint("own", -1.0, 1.0, q)),
        Append("bad", Set("own/upper", "x")),
    ]
    bad = encode_changes(batch, DEFAULT_REGISTRY)
    answer = ask(cs, server.keys.change, json.dumps(bad))
    assert not answer["ok"] and answer["error"]["type"] == "HistoryError"
    assert "own/upper cannot hold str" in answer["error"]["message"]
    assert state(server)[0] == before[0] and server.model.data is before[1]
