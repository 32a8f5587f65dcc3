"""The persistent data tree: values at paths, with members of stored objects as sub-paths.

Containers are dicts (members: their string keys), lists and tuples (members: decimal
indices) and dataclass instances (members: their fields); every other value is a leaf.
Writing never mutates: it copies the containers along the path (copy-on-write), so an
earlier version of the tree stays valid and unchanged subtrees keep their identity — the
history uses both to find what an operation's change really touched.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any, TypeVar

from ..errors import PathError
from ._path import Path, is_part

__all__ = [
    "MISSING",
    "children",
    "find_instances",
    "get",
    "iter_paths",
    "lookup",
    "remove",
    "set_value",
]


class _Missing:
    __slots__ = ()

    def __repr__(self) -> str:
        return "MISSING"

    def __bool__(self) -> bool:
        return False


#: Sentinel for "no value at this path".
MISSING: Any = _Missing()


def _index(part: str, size: int) -> int | None:
    """The list index that ``part`` names: canonical ASCII decimal ('0', '12', not '01',
    '-1' or '²') below ``size``; None otherwise."""
    if not (part.isascii() and part.isdigit()) or (part[0] == "0" and part != "0"):
        return None
    if len(part) > len(str(size)):
        return None
    index = int(part)
    return index if index < size else None


def _member(container: Any, part: str) -> Any:
    kind = _MEMBERS.get(type(container), _MEMBERS)
    if kind is _MEMBERS:
        kind = _member_kind(type(container))
    if kind is _DICT:
        return container.get(part, MISSING)
    if kind is _SEQUENCE:
        index = _index(part, len(container))
        return MISSING if index is None else container[index]
    if kind is not None and part in kind:
        return getattr(container, part)
    return MISSING


_DICT, _SEQUENCE = "dict", "sequence"
#: per type: _DICT, _SEQUENCE, the dataclass' field names in order, or None for a leaf
_MEMBERS: dict[type, Any] = {}


def _member_kind(kind: type) -> Any:
    found = _MEMBERS.get(kind, _MEMBERS)
    if found is _MEMBERS:
        if issubclass(kind, dict):
            found = _DICT
        elif issubclass(kind, (list, tuple)):
            found = _SEQUENCE
        elif dataclasses.is_dataclass(kind):
            found = tuple(f.name for f in dataclasses.fields(kind))
        else:
            found = None
        _MEMBERS[kind] = found
    return found


def lookup(root: Any, path: Path, default: Any = MISSING) -> Any:
    """The value at ``path``, or ``default`` if nothing is there."""
    value = root
    for part in path:
        value = value.get(part, MISSING) if type(value) is dict else _member(value, part)
        if value is MISSING:
            return default
    return value


def get(root: Any, path: Path) -> Any:
    """The value at ``path``.

    Raises:
        PathError: naming the first part of the path that does not exist.
    """
    value = root
    for i, part in enumerate(path):
        value = _member(value, part)
        if value is MISSING:
            raise PathError(f"nothing at {Path(path[: i + 1])}", path=path)
    return value


def _with_member(container: Any, part: str, value: Any, path: Path, level: int) -> Any:
    try:
        return _replace_member(container, part, value)
    except LookupError as exc:
        where = Path(path[: level + 1])
        raise PathError(str(exc).replace("@", str(where)), path=where) from None


def _replace_member(container: Any, part: str, value: Any) -> Any:
    """``container`` with member ``part`` set to ``value``; LookupError with '@' for the path."""
    if isinstance(container, dict):
        new = dict(container)
        if value is MISSING:
            if part not in new:
                raise LookupError("cannot remove @: nothing there")
            del new[part]
        else:
            new[part] = value
        return new
    if isinstance(container, (list, tuple)):
        index = _index(part, len(container))
        if index is None:
            raise LookupError(
                f"@: index {part[:40]!r} is out of range for a sequence of {len(container)} "
                "(indices are 0, 1, ... in decimal)"
            )
        if value is MISSING:
            raise LookupError("cannot remove item @ of a sequence; set the sequence")
        items = list(container)
        items[index] = value
        return items if isinstance(container, list) else type(container)(items)
    if dataclasses.is_dataclass(container) and not isinstance(container, type):
        names = [f.name for f in dataclasses.fields(container)]
        if part not in names:
            raise LookupError(
                f"@: {type(container).__name__} has no member {part!r}; members: {', '.join(names)}"
            )
        if value is MISSING:
            raise LookupError("cannot remove field @; set it instead")
        try:  # the dataclass validates its members (a Constraint's bound is a number)
            return dataclasses.replace(container, **{part: value})
        except (TypeError, ValueError) as exc:
            raise LookupError(
                f"@ cannot hold {type(value).__name__} {value!r:.40}: {exc}"
            ) from None
    raise LookupError(f"the parent of @ holds a {type(container).__name__}, which has no members")


def _parents(root: Any, path: Path) -> list[Any]:
    """The containers from the root down to ``path``'s parent (which must exist)."""
    if not path:
        raise PathError("cannot replace the root of the data tree", path=path)
    chain = [root]
    for i, part in enumerate(path[:-1]):
        nxt = _member(chain[-1], part)
        if nxt is MISSING:
            raise PathError(
                f"cannot write {path}: its parent {Path(path[: i + 1])} does not exist",
                path=path,
            )
        chain.append(nxt)
    return chain


def set_value(root: Any, path: Path, value: Any) -> Any:
    """A new root with ``value`` at ``path`` (``MISSING`` removes it); ``root`` is untouched.

    The parent of ``path`` must exist.

    Raises:
        PathError: if the parent is missing or cannot hold the member.
    """
    chain = _parents(root, path)
    new = value
    for i in range(len(path) - 1, -1, -1):
        new = _with_member(chain[i], path[i], new, path, i)
    return new


def set_owned(root: Any, path: Path, value: Any, owned: dict[tuple, Any]) -> Any:
    """:func:`set_value` that mutates, in place, the dicts and lists it created itself.

    ``owned`` maps container paths to the containers this writer copied (it adds every
    copy it makes). A container is mutated only while ``owned`` still holds it at its
    path, so nothing anyone else holds is ever changed: clear ``owned`` before a state is
    kept or exposed. Writing n siblings into one dict then costs O(n), not O(n²).
    """
    chain = _parents(root, path)
    new = value
    for i in range(len(path) - 1, -1, -1):
        container, key = chain[i], path[:i]
        if owned.get(key) is container and type(container) in (dict, list):
            _mutate(container, path[i], new, path, i)
            return root
        new = _with_member(container, path[i], new, path, i)
        owned[key] = new
    return new


def _mutate(container: Any, part: str, value: Any, path: Path, level: int) -> None:
    if type(container) is dict:
        if value is not MISSING:
            container[part] = value
            return
        if part in container:
            del container[part]
            return
    else:
        index = _index(part, len(container))
        if index is not None and value is not MISSING:
            container[index] = value
            return
    _with_member(container, part, value, path, level)  # raises the PathError set_value would
    raise AssertionError("unreachable")  # pragma: no cover


def remove(root: Any, path: Path) -> Any:
    """A new root without the value at ``path``."""
    return set_value(root, path, MISSING)


def children(value: Any) -> Iterator[tuple[str, Any]]:
    """The addressable members of a container as (part, value) pairs; none for a leaf."""
    if isinstance(value, dict):
        # keys that cannot be path parts (non-strings, '$', '/' ...) are stored, not addressed
        yield from ((k, v) for k, v in value.items() if is_part(k))
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield str(i), item
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield f.name, getattr(value, f.name)


def iter_paths(root: Any, prefix: Path, depth: int | None = None) -> Iterator[Path]:
    """Paths strictly below ``prefix`` down to ``depth`` levels (None: all), in pre-order.
    A stored :class:`Path` value (a frame's ``parent``) is listed, not its parts."""

    def walk(path: Path, value: Any, level: int) -> Iterator[Path]:
        if (depth is not None and level >= depth) or isinstance(value, Path):
            return
        for part, child in children(value):
            below = tuple.__new__(Path, (*path, part))
            yield below
            yield from walk(below, child, level + 1)

    yield from walk(prefix, get(root, prefix), 0)


T = TypeVar("T")


def find_instances(value: Any, path: Path, cls: type[T]) -> Iterator[tuple[Path, T]]:
    """Every instance of ``cls`` at or below ``path`` (not looking inside the instances,
    nor into stored :class:`Path` values), in pre-order (the order of :func:`children`)."""
    found: list[tuple[Path, T]] = []
    if isinstance(value, cls):
        found.append((path, value))
    else:
        _collect(value, tuple(path), cls, found)
    return iter(found)


#: :func:`_member_kind`, except that stored Paths are leaves
_KINDS: dict[type, Any] = {}


def _kind(kind: type) -> Any:
    found = _KINDS.get(kind, _KINDS)
    if found is _KINDS:
        found = _KINDS[kind] = None if issubclass(kind, Path) else _member_kind(kind)
    return found


def _collect(value: Any, parts: tuple[str, ...], cls: type, found: list) -> None:
    """:func:`find_instances` below ``value`` (itself not an instance): one call per
    container, leaves are skipped without a call (URDF loading walks ~60 values a link)."""
    kind = _kind(type(value))
    if kind is None:
        return
    kinds = _KINDS
    if kind is _DICT:
        for part, child in value.items():
            if isinstance(child, cls):
                if is_part(part):
                    found.append((tuple.__new__(Path, (*parts, part)), child))
            elif kinds.get(type(child), kinds) is not None and is_part(part):
                _collect(child, (*parts, part), cls, found)
        return
    if kind is _SEQUENCE:
        for index, child in enumerate(value):
            if isinstance(child, cls):
                found.append((tuple.__new__(Path, (*parts, str(index))), child))
            elif kinds.get(type(child), kinds) is not None:
                _collect(child, (*parts, str(index)), cls, found)
        return
    for name in kind:
        child = getattr(value, name)
        if isinstance(child, cls):
            found.append((tuple.__new__(Path, (*parts, name)), child))
        elif kinds.get(type(child), kinds) is not None:
            _collect(child, (*parts, name), cls, found)
