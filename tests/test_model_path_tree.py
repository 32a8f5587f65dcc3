from dataclasses import dataclass

import pytest

from kineverse.errors import PathError
from kineverse.model import MISSING, Path
from kineverse.model._tree import get, iter_paths, lookup, remove, set_value


def test_paths_parse_join_and_compare():
    p = Path("a/b/c")
    assert p == Path(("a", "b", "c")) == Path("a") / "b" / "c" == Path("a") / Path("b/c")
    assert hash(p) == hash(Path(("a", "b", "c")))
    assert str(p) == "a/b/c" and repr(p) == "Path('a/b/c')"
    assert p.parent == Path("a/b") and p.name == "c"
    assert Path() == Path("") and str(Path()) == "" and len(Path()) == 0
    assert Path("a/b").is_prefix_of(p) and p.is_prefix_of(p) and not p.is_prefix_of(Path("a"))
    assert not Path("a/bb").is_prefix_of(Path("a/b/c"))
    assert p.overlaps(Path("a")) and Path("a").overlaps(p) and not p.overlaps(Path("a/x"))
    assert p.relative_to(Path("a")) == Path("b/c")
    assert list(Path("a/b").prefixes()) == [Path(), Path("a"), Path("a/b")]
    assert Path(("items", 3)) == Path("items/3")


@pytest.mark.parametrize("bad", ["a//b", "/a", "a/", "a b", "a/*", "x$", ("a", ""), ("a/b",)])
def test_malformed_paths_are_rejected(bad):
    with pytest.raises(PathError):
        Path(bad)


@dataclass(frozen=True)
class Link:
    name: str
    pose: float
    children: tuple = ()


def test_members_of_stored_objects_are_sub_paths():
    root = {"robot": {"links": {"base": Link("base", 1.0, ("x", "y"))}, "list": [1, {"k": 2}]}}
    assert get(root, Path("robot/links/base/pose")) == 1.0
    assert get(root, Path("robot/links/base/children/1")) == "y"
    assert get(root, Path("robot/list/1/k")) == 2
    assert lookup(root, Path("robot/links/base/mass")) is MISSING
    with pytest.raises(PathError, match="robot/links/arm"):
        get(root, Path("robot/links/arm/pose"))


def test_writes_copy_on_write_and_keep_unchanged_subtrees():
    base = Link("base", 1.0)
    root = {"robot": {"links": {"base": base}, "other": {"x": 1}}}
    new = set_value(root, Path("robot/links/base/pose"), 2.0)
    assert root["robot"]["links"]["base"].pose == 1.0  # untouched
    assert new["robot"]["links"]["base"].pose == 2.0
    assert new["robot"]["other"] is root["robot"]["other"]  # shared, not copied
    gone = remove(new, Path("robot/other"))
    assert "other" not in gone["robot"] and "other" in new["robot"]
    listed = set_value({"l": [1, 2]}, Path("l/1"), 5)
    assert listed == {"l": [1, 5]}


@pytest.mark.parametrize(
    "path,match",
    [
        ("missing/x", "parent missing does not exist"),
        ("robot/links/base/mass", "no member"),
        ("robot/links/base/pose/x", "float, which has no members"),
        ("robot/seq/7", "out of range"),
        ("", "root"),
    ],
)
def test_bad_writes_name_the_path(path, match):
    root = {"robot": {"links": {"base": Link("base", 1.0)}, "seq": [0]}}
    with pytest.raises(PathError, match=match):
        set_value(root, Path(path), 1)


def test_listing_paths_to_a_depth():
    root = {"a": {"b": {"c": 1}, "d": 2}, "e": 3}
    assert list(iter_paths(root, Path())) == [
        Path("a"),
        Path("a/b"),
        Path("a/b/c"),
        Path("a/d"),
        Path("e"),
    ]
    assert list(iter_paths(root, Path(), depth=1)) == [Path("a"), Path("e")]
    assert list(iter_paths(root, Path("a"), depth=1)) == [Path("a/b"), Path("a/d")]


def test_listing_paths_does_not_descend_into_stored_paths():
    from kineverse.kinematics import Frame
    from kineverse.model import Create, Model

    m = Model()
    m.append("w", Create("world", Frame()))
    m.append("l", Create("link", Frame(parent=Path("world"))))
    listed = [str(p) for p in m.paths("link")]
    assert "link/parent" in listed and not any(p.startswith("link/parent/") for p in listed)
