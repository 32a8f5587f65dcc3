"""Malformed and oversized expression and model documents give typed errors (issue 17, 6/10)."""

import json

import pytest

import kineverse.math as km
import kineverse.math._serialize as ser
import kineverse.model._codec as codec
from kineverse.errors import KineverseError, LimitError, PathError, SerializationError
from kineverse.model import DEFAULT_REGISTRY, Create, Decoder, Model, Path, Set


def expr_doc(nodes, exprs=None, root=0, customs=()):
    return {
        "format": "kineverse.expr",
        "version": 1,
        "nodes": nodes,
        "exprs": exprs if exprs is not None else [{"shape": [1, 1], "data": [0]}],
        "customs": list(customs),
        "root": root,
    }


def nested(depth, leaf=0):
    value = leaf
    for _ in range(depth):
        value = [value]
    return value


def test_a_constant_too_large_for_a_float_is_a_limit_error():
    with pytest.raises(LimitError, match=r"nodes\[0\]") as info:
        km.from_json(expr_doc([["const", 10**400]]))
    assert info.value.limit == "MAX_INT"


def test_an_empty_matrix_of_fifty_million_columns_is_not_allocated():
    doc = expr_doc([], exprs=[{"shape": [0, 50_000_000], "data": []}])
    with pytest.raises(LimitError, match=r"exprs\[0\]") as info:
        km.from_json(doc)
    assert info.value.limit == "MAX_ELEMENTS"


def test_the_elements_of_all_matrices_together_are_bounded(monkeypatch):
    monkeypatch.setattr(ser, "MAX_ELEMENTS", 100)
    block = {"shape": [6, 6], "data": [0] * 36}
    km.from_json(expr_doc([["const", 1.0]], exprs=[block, block]))  # 2 * (36 + 12) = 96
    with pytest.raises(LimitError, match="MAX_ELEMENTS"):
        km.from_json(expr_doc([["const", 1.0]], exprs=[block, block, block]))


def test_the_node_table_is_bounded(monkeypatch):
    monkeypatch.setattr(ser, "MAX_NODES", 10)
    with pytest.raises(LimitError, match="MAX_NODES") as info:
        km.from_json(expr_doc([["const", 1.0]] * 11))
    assert info.value.value == 11


def test_deeply_nested_roots_are_a_limit_error_not_a_recursion_error():
    with pytest.raises(LimitError, match="MAX_DEPTH"):
        km.from_json(expr_doc([["const", 1.0]], root=nested(5000)))
    assert km.from_json(expr_doc([["const", 1.0]], root=nested(50)))  # deep enough for data


def custom_chain(n):
    """customs[k] has the value of customs[k + 1]: nesting n deep, listed outermost first."""
    nodes = [["custom", k] for k in range(n)] + [["const", 1.0]]
    exprs = [{"shape": [1, 1], "data": [k]} for k in range(n + 1)]
    customs = [{"value": k + 1, "base": None, "entries": []} for k in range(n)]
    return expr_doc(nodes, exprs=exprs, customs=customs)


def test_chains_of_custom_nodes_deeper_than_the_limit_are_rejected():
    assert km.from_json(custom_chain(50)).is_identical(km.from_json(custom_chain(50)))
    with pytest.raises(LimitError, match=r"MAX_DEPTH") as info:
        km.from_json(custom_chain(3000))
    assert info.value.limit == "MAX_DEPTH"


def decoder(exprs=None):
    table = km.to_json(exprs) if exprs is not None else None
    return Decoder(DEFAULT_REGISTRY, table)


@pytest.mark.parametrize(
    "value",
    [
        {"$expr": True},
        {"$expr": 1.0},
        {"$path": "a", "$symbol": "x__position"},
        {"$expr": 0, "extra": 1},
        {"$tuple": [1], "$array": [1.0]},
        {"$type": "Frame", "fields": {}, "other": 2},
        {"$array": [[1.0], [1.0, 2.0]]},
        {"$array": "no"},
        {"$dict": [[1]]},
        {"$float": 1.0},
        {"$nope": 1},
    ],
)
def test_malformed_tagged_objects_are_serialization_errors(value):
    with pytest.raises(SerializationError):
        decoder([km.Position("x"), km.Position("y")]).decode(value)


def test_deep_values_are_a_limit_error():
    with pytest.raises(LimitError, match="MAX_DEPTH"):
        decoder().decode(nested(5000))
    with pytest.raises(LimitError, match="MAX_DEPTH"):
        decoder().decode({"$tuple": nested(5000)})


def test_integers_beyond_64_bits_are_a_limit_error():
    assert decoder().decode(2**63 - 1) == 2**63 - 1
    with pytest.raises(LimitError, match="MAX_INT"):
        decoder().decode([1, 2**64])


def test_arrays_are_bounded(monkeypatch):
    monkeypatch.setattr(ser, "MAX_ELEMENTS", 10)
    with pytest.raises(LimitError, match="MAX_ELEMENTS"):
        decoder().decode({"$array": [0.0] * 11})


def test_model_load_of_an_overflowing_constant_is_typed():
    model = Model()
    model.append("c", Set(Path("c"), km.Position("x") * 3.0))
    doc = json.loads(json.dumps(model.save()))
    consts = [n for n in doc["exprs"]["nodes"] if n[0] == "const"]
    consts[0][1] = 10**400
    with pytest.raises(LimitError):
        Model.load(doc)


def test_model_load_of_deep_nesting_is_typed():
    doc = {
        "format": "kineverse.model",
        "version": 1,
        "operations": [
            {"tag": "s", "type": "Create", "params": {"path": "a", "value": nested(3000)}}
        ],
        "exprs": None,
    }
    with pytest.raises(LimitError):
        Model.load(doc)


def test_read_json_turns_parser_recursion_into_a_limit_error():
    with pytest.raises(LimitError, match="MAX_DEPTH"):
        codec.read_json("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SerializationError, match="not valid JSON"):
        codec.read_json('{"a": ')
    with pytest.raises(SerializationError, match="UTF-8"):
        codec.read_json(b"\xff\xfe{}")
    assert codec.read_json(b'{"a": [1]}') == {"a": [1]}


@pytest.mark.parametrize("part", ["\u00b2", "\u0661", "01", "-1", "9" * 5000])
def test_path_parts_that_are_not_list_indices_name_nothing(part):
    model = Model()
    model.append("a", Create(Path("l"), [1, 2, 3]))
    assert not model.has(f"l/{part}")
    with pytest.raises(PathError):
        model.get(f"l/{part}")
    with pytest.raises(KineverseError):
        model.append("b", Set(Path(f"l/{part}"), 5))
    assert model.get("l") == [1, 2, 3]


@pytest.mark.parametrize(
    "content, message",
    [
        ("[" * 5000 + "]" * 5000, "MAX_DEPTH"),
        (b"\xff\xfe not utf-8", "UTF-8"),
        (
            '{"format": "kineverse.model", "version": 1, "operations": [], '
            '"exprs": {"format": "kineverse.expr", "version": 1, "nodes": [["const", 1e999999]], '
            '"exprs": [{"shape": [0, 50000000], "data": []}], "customs": [], "root": [0]}}',
            "MAX_ELEMENTS",
        ),
    ],
)
def test_cli_load_reports_bad_files_without_a_traceback(tmp_path, capsys, content, message):
    from kineverse.cli import main

    path = tmp_path / "bad.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["load", str(path), "--timeout", "0.5"]) == 1
    err = capsys.readouterr().err
    assert "kineverse: error:" in err and message in err and "Traceback" not in err
