"""Paths into the data tree: ``Path("pr2/links/base_link/pose")``."""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import PathError

__all__ = ["Path", "PathLike", "escape_part", "is_part", "unescape_part"]

_FORBIDDEN = set("/*$?#") | {" ", "\t", "\n", "\r"}
#: The most parts a path may have: a data tree as deep as a request can make it stays
#: cheap to walk and encodable (writes at depth 600 took seconds per part; a tree 1,000
#: levels deep could not be encoded at all).
MAX_PARTS = 128


def is_part(value: object) -> bool:
    """True if ``value`` can be one part of a path."""
    return isinstance(value, str) and bool(value) and _FORBIDDEN.isdisjoint(value)


def escape_part(name: str) -> str:
    """A path part for any non-empty name: ``%`` and the forbidden characters become
    ``%XX`` (``"iris/imu"`` → ``"iris%2Fimu"``); :func:`unescape_part` reverses it."""
    if not name:
        raise PathError("an empty name cannot be a path part", path=name)
    if "%" not in name and _FORBIDDEN.isdisjoint(name):
        return name
    return "".join(f"%{ord(c):02X}" if c in _FORBIDDEN or c == "%" else c for c in name)


def unescape_part(part: str) -> str:
    """The name that :func:`escape_part` turned into ``part``."""
    from urllib.parse import unquote

    return unquote(part)


class Path(tuple):
    """An immutable sequence of path parts; ``str(path)`` joins them with ``/``.

    ``Path("a/b/c")``, ``Path(("a", "b", "c"))`` and ``Path("a") / "b" / "c"`` are equal
    and hash alike (a Path is a tuple of strings). The empty path is the root. Parts are
    non-empty and contain none of ``/ * $ ? #`` or whitespace (they map onto Zenoh keys);
    list items are addressed by their decimal index. A path has at most
    :data:`MAX_PARTS` parts (PathError).
    """

    __slots__ = ()

    def __new__(cls, value: PathLike = ()) -> Path:
        if type(value) is Path:
            return value
        if isinstance(value, str):
            parts: tuple[str, ...] = tuple(value.split("/")) if value else ()
        else:
            parts = tuple(str(p) if isinstance(p, int) else p for p in value)
        for part in parts:
            if not is_part(part):
                raise PathError(
                    f"invalid path {value!r}: parts must be non-empty strings without "
                    "'/', '*', '$', '?', '#' or whitespace",
                    path=value,
                )
        if len(parts) > MAX_PARTS:
            raise PathError(
                f"path of {len(parts)} parts exceeds MAX_PARTS = {MAX_PARTS} "
                f"({'/'.join(parts[:4])}/...)",
                path="/".join(parts[:8]),
            )
        return tuple.__new__(cls, parts)

    def __str__(self) -> str:
        return "/".join(self)

    def __repr__(self) -> str:
        return f"Path({str(self)!r})"

    def __truediv__(self, other: PathLike) -> Path:
        if type(other) is str and is_part(other):
            return tuple.__new__(Path, (*self, other))  # one part: the usual case
        return tuple.__new__(Path, (*self, *Path(other)))

    def __getnewargs__(self) -> tuple[tuple[str, ...]]:
        return (tuple(self),)

    @property
    def parent(self) -> Path:
        """The path without its last part (the root's parent is the root)."""
        return tuple.__new__(Path, self[:-1])

    @property
    def name(self) -> str:
        """The last part ('' for the root)."""
        return self[-1] if self else ""

    def is_prefix_of(self, other: Path) -> bool:
        """True if ``other`` equals this path or lies below it."""
        return len(other) >= len(self) and other[: len(self)] == self

    def overlaps(self, other: Path) -> bool:
        """True if one path is a prefix of the other (changing one may change the other)."""
        n = min(len(self), len(other))
        return self[:n] == other[:n]

    def relative_to(self, prefix: Path) -> Path:
        """This path with ``prefix`` removed."""
        if not prefix.is_prefix_of(self):
            raise PathError(f"{self} is not below {prefix}", path=self)
        return tuple.__new__(Path, self[len(prefix) :])

    def prefixes(self) -> Iterable[Path]:
        """The root, then every ancestor, then the path itself."""
        for i in range(len(self) + 1):
            yield tuple.__new__(Path, self[:i])


#: What converts to a Path: a Path, a "a/b/c" string or a sequence of parts.
PathLike = Path | str | Iterable[str]
