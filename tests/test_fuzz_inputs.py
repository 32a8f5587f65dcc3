"""Fuzzing the URDF loader (mutations of real URDFs) and ``Model.load`` (mutations of saved
documents). Each try ends in success or the project's typed error, never another
exception; on error the model it was loaded into is unchanged; nothing the data names is
imported or run, and a confined load opens no file (an audit hook watches).
``--fuzz-long`` tries many more; the counts are printed at the end of the module."""

import copy
import json
import re
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import kineverse.math as km
from audit import NAMES, watch
from kineverse.errors import KineverseError
from kineverse.kinematics import DiffDriveJoint, Frame, insert_joint, load_urdf
from kineverse.model import Append, Create, Model, Replace, read_json
from robots import URDFS

_watch = watch  # the shared audit hook's record (tests/audit.py)
COUNTS: dict[str, dict[str, int]] = {}


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    if COUNTS:
        print("\ninput fuzz counts:", json.dumps(COUNTS))


def tally(kind, outcome):
    counts = COUNTS.setdefault(kind, {"tried": 0, "ok": 0, "error": 0})
    counts["tried"] += 1
    counts[outcome] += 1


def run(fuzz_examples, strategy, body, ci, many):
    @settings(
        max_examples=fuzz_examples(ci, many),
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def inner(case):
        body(case)

    inner()


def guarded(call, *, no_open=False):
    """``call()`` with the audit hook on; returns its result or the typed error."""
    _watch["seen"], _watch["on"], _watch["no_open"] = [], True, no_open
    try:
        return call()
    except KineverseError as exc:
        return exc
    finally:
        _watch["on"] = False
        assert _watch["seen"] == [], _watch["seen"]


# -- URDF ---------------------------------------------------------------------------------------
SOURCES = {name: URDFS[name].read_text(encoding="utf-8") for name in ("testbot", "panda", "ur5")}
ATTRIBUTE = re.compile(r'(\w+)="([^"]*)"')
VALUES = st.sampled_from(
    [
        "",
        "0",
        "-1",
        "-5",
        "1e308 1e308 1e308",
        "1_000",
        "0x10",
        "nan",
        "inf",
        "1 0",
        "0 0 0",
        "1 2 3 4",
        "/etc/passwd",
        "../../../etc/passwd",
        "file:///etc/shadow",
        "package:///etc/passwd",
        "package://pkg/../../x",
        "x" * 300,
        "fixed",
        "planar",
        "floating",
        "revolute",
        "prismatic",
        "continuous",
        "ghost",
        "\u00e9\u00df\u2603",
        "%00",
        "1e-320 0 0",
        "-0",
        "+.5e3",
        *NAMES,
    ]
) | st.text(max_size=12)


@st.composite
def urdf_mutations(draw):
    name = draw(st.sampled_from(sorted(SOURCES)))
    text = SOURCES[name]
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["attribute", "attribute", "delete", "duplicate", "bytes"]))
        if kind == "attribute":
            found = list(ATTRIBUTE.finditer(text))
            m = found[draw(st.integers(0, len(found) - 1))]
            value = draw(VALUES).replace('"', "&quot;").replace("<", "&lt;").replace("&", "&amp;")
            text = text[: m.start(2)] + value + text[m.end(2) :]
        else:
            a = draw(st.integers(0, len(text)))
            b = draw(st.integers(a, min(len(text), a + 400)))
            if kind == "delete":
                text = text[:a] + text[b:]
            elif kind == "duplicate":
                text = text[:b] + text[a:b] + text[b:]
            else:
                text = text[:a] + draw(st.text(max_size=8)) + text[a:]
    confine = draw(st.booleans())
    as_bytes = draw(st.sampled_from([None, "utf-8", "latin-1"]))
    return name, text, confine, as_bytes


def fresh_model():
    m = Model()
    m.append("keep", Create("keep", {"x": 1}))
    return m


def test_mutated_real_urdfs_load_or_give_typed_errors(fuzz_examples):
    from kineverse.kinematics import parse_urdf, urdf_operations
    from kineverse.model import Path

    state = {"model": fresh_model()}

    def body(case):
        name, text, confine, encoding = case
        source = text if encoding is None else text.encode(encoding, errors="replace")
        model = state["model"]
        before = (model.operations, model.data, model.version)

        def load():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                robot = parse_urdf(source, base_dir=URDFS[name].parent, confine_meshes=confine)
                return model.change(urdf_operations(robot, Path("robot")))

        result = guarded(load, no_open=True)  # the loader stats mesh files, never opens one
        if isinstance(result, KineverseError):
            tally("urdf", "error")
            assert (model.operations, model.data, model.version) == before
        else:
            tally("urdf", "ok")
            state["model"] = fresh_model()

    run(fuzz_examples, urdf_mutations(), body, ci=150, many=4000)


# -- Model.load ---------------------------------------------------------------------------------
def saved_documents():
    """Saved documents of real models: the testbot on a differential drive (custom
    gradient nodes, constraints, dataclasses, paths) and plain data with expressions."""
    robot = Model()
    robot.append("create world", Create("world", Frame()))
    load_urdf(robot, URDFS["testbot"], prefix="bot")
    obj = robot.get("bot")
    root = f"bot/links/{obj.root}"
    insert_joint(
        robot,
        "bot/joints/base",
        DiffDriveJoint("bot/joints/base", "world", root, wheel_radius=0.05, wheel_separation=0.3),
        after=f"create {root}",
    )
    plain = Model()
    q = km.Position("p/q")
    plain.append("a", Create("p", {"q": 0.5, "t": (1, 2.5), "l": [1, None, "s"]}))
    plain.append("e", Create("p/e", km.sin(q) * 2.0 + km.gt(q, 0.1)))
    return {"robot": robot.save(), "plain": plain.save()}


DOCS = {k: json.loads(json.dumps(v)) for k, v in saved_documents().items()}
BASES = {k: Model.load(v) for k, v in DOCS.items()}

json_leaf = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False)
    | st.text(max_size=6)
    | st.sampled_from(
        [*NAMES, "$expr", "$path", "$type", "$array", "const", "custom", "sym", "x__position"]
    )
)
json_values = st.recursive(
    json_leaf,
    lambda c: (
        st.lists(c, max_size=4)
        | st.dictionaries(
            st.text(max_size=6) | st.sampled_from(["$expr", "$path", "$type", "$tuple", "fields"]),
            c,
            max_size=3,
        )
    ),
    max_leaves=12,
)
SPECIAL = st.sampled_from(
    [
        10**400,
        2**64,
        -(2**63) - 1,
        True,
        [[[[[[[[[[[[0]]]]]]]]]]]],
        {"$expr": True},
        {"$path": "a", "$symbol": "x__position"},
        {"shape": [0, 50_000_000], "data": []},
        {"$type": "os.system", "fields": {}},
        ["const", 10**400],
        ["custom", 0],
        ["frobnicate", 0],
        {"$array": [[1.0], [1.0, 2.0]]},
        {"$array": ["1_000"]},
        "l/\u00b2",
    ]
)


def locations(doc):
    """Every (container, key) of a document, down to 50 levels."""
    out, todo = [], [(doc, 0)]
    while todo:
        value, depth = todo.pop()
        if depth > 50:
            continue
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for k, v in items:
            out.append((value, k))
            if isinstance(v, (dict, list)):
                todo.append((v, depth + 1))
    return out


@st.composite
def document_mutations(draw):
    name = draw(st.sampled_from(sorted(DOCS)))
    doc = copy.deepcopy(DOCS[name])
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 4]))):
        places = locations(doc)
        container, key = places[draw(st.integers(0, len(places) - 1))]
        kind = draw(st.sampled_from(["alike", "alike", "replace", "special", "delete", "deepen"]))
        old = container[key]
        if kind == "alike":  # a value of the same kind: more mutations get past the checks
            if isinstance(old, bool) or old is None:
                container[key] = draw(st.none() | st.booleans())
            elif isinstance(old, int):
                container[key] = draw(st.integers(-3, 2**65))
            elif isinstance(old, float):
                container[key] = draw(st.floats())
            elif isinstance(old, str):
                container[key] = draw(st.sampled_from([*NAMES, "", "x", old + "/x", old[:-1]]))
            else:
                container[key] = draw(json_values)
        elif kind == "replace":
            container[key] = draw(json_values)
        elif kind == "special":
            container[key] = copy.deepcopy(draw(SPECIAL))
        elif kind == "delete":
            del container[key]
        else:
            value = container[key]
            for _ in range(draw(st.sampled_from([2, 150, 1200]))):
                value = [value]
            container[key] = value
    return name, doc


def test_mutated_saved_documents_load_or_give_typed_errors(fuzz_examples):
    def body(case):
        name, doc = case
        loaded = guarded(lambda: Model.load(doc))
        if isinstance(loaded, KineverseError):
            tally("model_load", "error")
            return
        tally("model_load", "ok")
        assert loaded.replay().save() == loaded.save()  # the invariant holds for what loads
        base = BASES[name]
        before = (base.operations, base.data, base.version)
        changes = [
            Replace(t, op) if t in base.tags else Append(t, op) for t, op in loaded.operations
        ]
        applied = guarded(lambda: base.change(changes))
        if isinstance(applied, KineverseError):
            assert (base.operations, base.data, base.version) == before  # nothing changed
        else:
            BASES[name] = Model.load(DOCS[name])  # start the next try from the saved model

    run(fuzz_examples, document_mutations(), body, ci=150, many=4000)


@given(
    st.binary(max_size=200)
    | st.text(max_size=200).map(str.encode)
    | json_values.map(lambda v: json.dumps(v, allow_nan=True).encode())
)
@settings(max_examples=100, deadline=None, database=None)
def test_read_json_gives_typed_errors_for_any_bytes(data):
    result = guarded(lambda: read_json(data))
    tally("read_json", "error" if isinstance(result, KineverseError) else "ok")
