"""The version at which each path last changed, for optimistic concurrency."""

from __future__ import annotations

from collections.abc import Iterable

from ..model import Path

__all__ = ["PathVersions"]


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
