"""The version at which each path last changed, for optimistic concurrency: a change
request's ``expect`` is checked against it."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..model import Path
from ._protocol import ProtocolError, StaleError

__all__ = ["PathVersions", "check_expected"]


class PathVersions:
    """``of(p)``: the last model version that changed ``p``, something below it, or an
    ancestor of it (which replaces it); 0 if none did. O(depth) per path."""

    def __init__(self) -> None:
        self._at: dict[Path, int] = {}  # a change exactly at the path
        self._below: dict[Path, int] = {}  # a change at or below the path

    def update(self, changed: Iterable[str], version: int) -> None:
        for text in changed:
            path = Path(text)
            self._at[path] = version
            for n in range(len(path) + 1):
                self._below[Path(path[:n])] = version

    def of(self, path: Path) -> int:
        seen = self._below.get(path, 0)
        for n in range(len(path)):
            seen = max(seen, self._at.get(Path(path[:n]), 0))
        return seen


def check_expected(expect: Any, current: int, versions: PathVersions) -> None:
    """``{"version": v}``: the model (at version ``current``) must be at v; with
    ``"paths": [...]``: none of them (nor what is above or below them) changed after v.

    Raises:
        ProtocolError: ``expect`` is malformed.
        StaleError: the batch was computed at an older version.
    """
    if expect is None:
        return
    if not isinstance(expect, dict) or not {"version"} <= set(expect) <= {"version", "paths"}:
        raise ProtocolError('\'expect\' must be {"version": n} or {"version": n, "paths": [...]}')
    version, paths = expect["version"], expect.get("paths")
    if type(version) is not int:
        raise ProtocolError("'expect.version' must be an integer")
    if paths is None:
        if version != current:
            raise StaleError(
                f"the batch was computed at model version {version}, the model is at "
                f"{current}: read again and resubmit",
                version=current,
            )
        return
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise ProtocolError("'expect.paths' must be a list of paths")
    for p in paths:
        seen = versions.of(Path(p))
        if seen > version:
            raise StaleError(
                f"{p or '<root>'} changed at version {seen}, after version {version} the "
                "batch was computed at: read again and resubmit",
                version=current,
                path=p,
            )
