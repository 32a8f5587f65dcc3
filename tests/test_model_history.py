import math
from dataclasses import dataclass

import pytest

import kineverse.math as km
from kineverse.errors import HistoryError, OperationError
from kineverse.model import (
    Append,
    Apply,
    Create,
    Delete,
    Input,
    InsertAfter,
    InsertBefore,
    Model,
    Operation,
    Output,
    Path,
    Remove,
    Replace,
    Set,
    operation,
    operation_type,
)


def ref(p):
    return Path(p)


def test_thesis_fig_3_5_later_writes_do_not_reach_back():
    m = Model()
    m.append("create foo", Set("foo", 4))
    m.append("create bar", Set("bar", 2))
    m.append("prod", Apply("prod", "mul", (ref("foo"), ref("bar"))))
    m.append("result", Apply("result", "sin", (ref("prod"),)))
    assert m["prod"] == 8 and m["result"] == pytest.approx(math.sin(8))
    stats = m.append("overwrite foo", Set("foo", 10))
    assert m["foo"] == 10 and m["prod"] == 8  # prod read foo at its own position
    assert stats.rerun_tags == ("overwrite foo",)
    stats = m.replace("create foo", Set("foo", 5))
    assert m["prod"] == 10 and m["result"] == pytest.approx(math.sin(10)) and m["foo"] == 10
    assert stats.rerun_tags == ("create foo", "prod", "result")
    assert stats.reused == 2


def test_insert_before_reads_the_state_at_its_position():
    m = Model()
    m.append("a", Set("my_var", 5))
    m.append("double", Apply("my_var", "mul", (ref("my_var"), 2)))
    assert m["my_var"] == 10
    m.insert_before("double", "plus3", Apply("my_var", "add", (ref("my_var"), 3)))
    assert m["my_var"] == 16
    m.remove("plus3")
    assert m["my_var"] == 10


def test_values_never_compound_over_partial_rebuilds():
    m = Model()
    m.append("b", Set("b", 2))
    m.append("v", Set("v", 1))
    m.append("v = b*v", Apply("v", "mul", (ref("b"), ref("v"))))
    assert m["v"] == 2
    for b in (3, 4, 5):
        m.replace("b", Set("b", b))
        assert m["v"] == b
    m.remove("v = b*v")
    assert m["v"] == 1


def test_inserting_an_operation_that_reads_a_path_without_history_fails():
    m = Model()
    m.append("a", Set("a", 1))
    before = (m.operations, m.data, m.version)
    with pytest.raises(HistoryError, match="reads nope, which nothing before it writes") as e:
        m.insert_before("a", "reader", Apply("x", "identity", (ref("nope"),)))
    assert e.value.tag == "reader" and e.value.path == Path("nope")
    assert (m.operations, m.data, m.version) == before
    with pytest.raises(HistoryError, match="reads a"):  # a is written only after it
        m.insert_before("a", "early", Apply("x", "identity", (ref("a"),)))


def test_removing_the_founding_writer_of_a_read_path_fails_but_a_second_writer_may_go():
    m = Model()
    m.append("make a", Set("a", 1))
    m.append("make a again", Set("a", 2))
    m.append("use a", Apply("b", "add", (ref("a"), 1)))
    m.remove("make a again")  # 'use a' is re-homed onto the founding writer
    assert m["b"] == 2
    data = m.data
    with pytest.raises(HistoryError, match=r"'use a'.*reads a") as e:
        m.remove("make a")
    assert e.value.tag == "use a"
    assert m.data is data and m.tags == ["make a", "use a"]


def test_dependents_are_rehomed_onto_an_inserted_writer():
    m = Model()
    m.append("w1", Set("x", 1))
    m.append("r", Apply("y", "mul", (ref("x"), 10)))
    m.insert_before("r", "w2", Set("x", 7))
    assert m["y"] == 70
    m.remove("w2")
    assert m["y"] == 10


@pytest.mark.parametrize(
    "changes,match",
    [
        ([Append("a", Set("z", 0))], "duplicate tag 'a'"),
        ([InsertBefore("ghost", "n", Set("z", 0))], "unknown tag 'ghost'"),
        ([InsertAfter("ghost", "n", Set("z", 0))], "unknown tag 'ghost'"),
        ([Replace("ghost", Set("z", 0))], "unknown tag 'ghost'"),
        ([Delete("ghost")], "unknown tag 'ghost'"),
        ([Append("", Set("z", 0))], "non-empty"),
        ([Append("n", "not an op")], "not an Operation"),
        ([Append("ok", Set("z", 0)), Delete("ghost")], "unknown tag"),  # whole batch fails
        ([Append("n", Set("missing/child", 0))], "parent missing does not exist"),
        ([Append("n", Create("a", 5))], "already exists"),
        ([Append("n", Remove("nothing"))], "nothing is there"),
        ([Append("n", Apply("z", "truediv", (ref("a"), 0)))], "ZeroDivisionError"),
    ],
)
def test_invalid_changes_are_rejected_and_change_nothing(changes, match):
    m = Model()
    m.append("a", Set("a", 1))
    m.append("b", Apply("b", "add", (ref("a"), 1)))
    before = (m.operations, m.data, m.version, m.stats)
    with pytest.raises(HistoryError, match=match):
        m.change(changes)
    assert (m.operations, m.data, m.version, m.stats) == before


def test_batches_apply_atomically():
    m = Model()
    with m.batch():
        m.append("a", Set("a", 1))
        m.append("b", Apply("b", "add", (ref("a"), 1)))
        assert m.tags == []  # nothing applied inside the block
    assert m["b"] == 2 and m.version == 1
    with pytest.raises(RuntimeError):
        with m.batch():
            m.replace("a", Set("a", 100))
            raise RuntimeError("abort")
    assert m["a"] == 1


def test_incrementality_three_independent_chains():
    m = Model()
    changes = []
    for chain in "ABC":
        changes.append(Append(f"{chain}0", Set(f"{chain}", 0)))
        changes += [
            Append(f"{chain}{i}", Apply(chain, "add", (ref(chain), 1))) for i in range(1, 100)
        ]
    m.change(changes)
    assert m["A"] == m["B"] == m["C"] == 99
    stats = m.insert_after("A0", "A-extra", Apply("A", "add", (ref("A"), 1000)))
    assert m["A"] == 1099 and m["B"] == m["C"] == 99
    assert stats.rerun == 100  # the new op plus A1..A99
    assert set(stats.rerun_tags) == {"A-extra", *(f"A{i}" for i in range(1, 100))}
    assert stats.reused == 200  # all of B and C re-applied without running


def test_a_rerun_that_yields_an_equal_number_stops_the_propagation():
    m = Model()
    m.append("x", Set("x", 0))
    m.append("y", Apply("y", "mul", (ref("x"), 0)))
    m.append("z", Apply("z", "add", (ref("y"), 1)))
    stats = m.replace("x", Set("x", 5))
    assert stats.rerun_tags == ("x", "y")  # y is still 0, so z is not re-run
    assert m["z"] == 1


def test_removing_an_operation_restores_fresh_values_not_stale_ones():
    m = Model()
    m.append("x", Set("x", 1))
    m.append("y", Apply("y", "add", (ref("x"), 1)))
    m.append("x2", Set("x", 5))
    m.append("z", Apply("z", "add", (ref("x"), 1)))
    m.replace("x", Set("x", 3))
    m.remove("x2")
    assert m["y"] == 4 and m["z"] == 4 and m["x"] == 3


def test_partial_reads_of_an_object_rerun_only_when_their_member_changes():
    @dataclass(frozen=True)
    class Pair:
        left: float
        right: float

    m = Model()
    m.append("pair", Set("pair", Pair(1.0, 2.0)))
    m.append("use left", Apply("l", "mul", (ref("pair/left"), 2)))
    m.append("use pair", Apply("both", "identity", (ref("pair"),)))
    stats = m.append("set right", Set("pair/right", 5.0))
    assert stats.rerun_tags == ("set right",)
    stats = m.insert_after("pair", "move right", Set("pair/right", 7.0))
    # 'set right' reads nothing: its recorded write is re-applied, not re-run
    assert stats.rerun_tags == ("move right", "use pair")
    assert m["both"] == Pair(1.0, 7.0) and m["pair"] == Pair(1.0, 5.0) and m["l"] == 2.0


# --- defining operations ---------------------------------------------------------------------
@operation_type
@dataclass(frozen=True)
class ScaleValue(Operation):
    out: Output
    x: Input
    factor: float = 2.0

    def compute(self, x):
        return x * self.factor


@operation(outputs=("total", "count"))
def summarize(a: Input, b: Input, bonus: float = 0.0):
    return {"total": a + b + bonus, "count": 2}


def test_dataclass_and_function_operations_declare_reads_and_writes():
    op = ScaleValue("y", "x", factor=3.0)
    assert op.reads() == (Path("x"),) and op.writes() == (Path("y"),)
    s = summarize("t", "c", a="a", b="b", bonus=1.0)
    assert s.reads() == (Path("a"), Path("b")) and s.writes() == (Path("t"), Path("c"))
    m = Model()
    m.append("x", Set("x", 2.0))
    m.append("a", Set("a", 1.0))
    m.append("b", Set("b", 4.0))
    m.append("scale", op)
    m.append("sum", s)
    assert m["y"] == 6.0 and m["t"] == 6.0 and m["c"] == 2


def test_operations_work_on_expressions():
    q = km.Position("q")
    m = Model()
    m.append("joint", Set("joint", {}))
    m.append("q", Set("joint/pos", q))
    m.append("pose", Apply("joint/pose", "matmul", (km.translation(1, 0, 0), ref("joint/pos"))))
    m.replace("pose", Apply("joint/pose", "identity", (ref("joint/pos"),)))
    assert m["joint/pose"] is q


def test_bad_operation_definitions_and_results_are_reported():
    with pytest.raises(OperationError, match="not a valid path"):
        ScaleValue("bad path", "x")
    with pytest.raises(OperationError, match="unknown function"):
        Apply("y", "no_such_function", ())

    @dataclass(frozen=True)
    class Sloppy(Operation):
        out: Output
        other: Output

        def compute(self):
            return {"out": 1}

    m = Model()
    with pytest.raises(HistoryError, match="must return a dict"):
        m.append("sloppy", Sloppy("o", "p"))


def test_registry_names_are_unique_but_a_redefinition_may_replace_itself():
    from kineverse.model import Registry

    registry = Registry()

    def make():
        @dataclass(frozen=True)
        class Twice(Operation):
            out: Output

        return Twice

    first, again = make(), make()
    registry.add_operation(first)
    registry.add_operation(again)  # same module and qualified name: a re-run definition
    assert registry.get_operation("Twice") is again

    @dataclass(frozen=True)
    class Twice(Operation):
        out: Output

    with pytest.raises(ValueError, match="already registered"):
        registry.add_operation(Twice)
