"""Property test of the history invariant: incremental model == fresh replay."""

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from kineverse.errors import HistoryError
from kineverse.model import (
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
)

PATHS = ["a", "b", "c", "d"]
path = st.sampled_from(PATHS)
small = st.integers(-3, 3)

ops = st.one_of(
    st.builds(lambda p, v: Set(p, v), path, small),
    st.builds(lambda p, v: Create(p, v), path, small),
    st.builds(lambda p: Remove(p), path),
    st.builds(lambda p, q, v: Apply(p, "add", (Path(q), v)), path, path, small),
    st.builds(lambda p, q, r: Apply(p, "sub", (Path(q), Path(r))), path, path, path),
    st.builds(lambda p: Apply(p, "add", (Path(p), 1)), path),  # reads what it writes
)


@st.composite
def change(draw, tags):
    kind = draw(st.sampled_from(["append", "before", "after", "replace", "remove"]))
    new_tag = f"t{draw(st.integers(0, 10_000))}"
    op = draw(ops)
    if kind == "append" or not tags:
        return Append(new_tag, op)
    ref = draw(st.sampled_from(tags))
    return {
        "before": InsertBefore(ref, new_tag, op),
        "after": InsertAfter(ref, new_tag, op),
        "replace": Replace(ref, op),
        "remove": Delete(ref),
    }[kind]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_incremental_model_always_equals_a_fresh_replay(data):
    m = Model()
    for _ in range(data.draw(st.integers(1, 12), label="initial")):
        try:
            m.change([Append(f"i{len(m.tags)}x{data.draw(st.integers(0, 99))}", data.draw(ops))])
        except HistoryError:
            pass
    for _ in range(data.draw(st.integers(1, 15), label="changes")):
        batch = [data.draw(change(m.tags)) for _ in range(data.draw(st.integers(1, 3)))]
        before_ops, before_data, before_version = m.operations, m.data, m.version
        try:
            m.change(batch)
        except HistoryError:
            assert m.operations == before_ops
            assert m.data is before_data
            assert m.version == before_version
            continue
        event("accepted")
        fresh = m.replay()
        assert m.data == fresh.data
        assert m.operations == fresh.operations
