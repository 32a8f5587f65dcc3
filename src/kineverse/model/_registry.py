"""Registries of the names that persisted data may use.

Saved models and snapshots name operation types, data types and functions only by these
registered names; loading never imports or runs anything else. :data:`DEFAULT_REGISTRY`
holds the built-in kinds; pass your own :class:`Registry` (e.g. ``DEFAULT_REGISTRY.copy()``
plus your additions) to keep a program's extensions separate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from ..errors import SerializationError

__all__ = ["DEFAULT_REGISTRY", "Registry"]

T = TypeVar("T")


def _redefinition(old: Any, new: Any) -> bool:
    """The same definition run again (a reloaded module, a re-run notebook cell)."""
    return getattr(old, "__module__", None) == getattr(new, "__module__", None) and getattr(
        old, "__qualname__", None
    ) == getattr(new, "__qualname__", None)


class Registry:
    """Operation types, data types (dataclasses) and functions, each by a unique name."""

    def __init__(self) -> None:
        self.operations: dict[str, type] = {}
        self.types: dict[str, type] = {}
        self.functions: dict[str, Callable[..., Any]] = {}

    def copy(self) -> Registry:
        new = Registry()
        new.operations = dict(self.operations)
        new.types = dict(self.types)
        new.functions = dict(self.functions)
        return new

    @staticmethod
    def _add(table: dict[str, Any], kind: str, name: str, item: Any) -> None:
        existing = table.get(name)
        if existing is not None and existing is not item and not _redefinition(existing, item):
            raise ValueError(
                f"{kind} name {name!r} is already registered for {existing!r}; pass another name"
            )
        table[name] = item

    def add_operation(self, cls: type, name: str | None = None) -> type:
        name = name or cls.__name__
        self._add(self.operations, "operation", name, cls)
        return cls

    def add_type(self, cls: type[T], name: str | None = None) -> type[T]:
        self._add(self.types, "data type", name or cls.__name__, cls)
        return cls

    def add_function(self, fn: Callable[..., Any], name: str | None = None) -> Callable[..., Any]:
        self._add(self.functions, "function", name or fn.__name__, fn)
        return fn

    @staticmethod
    def _find(table: dict[str, Any], kind: str, name: str) -> Any:
        try:
            return table[name]
        except KeyError:
            known = ", ".join(sorted(table)) or "none"
            raise SerializationError(
                f"unknown {kind} {name!r}; registered: {known}. Register it with the "
                f"Registry used for loading"
            ) from None

    def get_operation(self, name: str) -> type:
        return self._find(self.operations, "operation type", name)

    def get_type(self, name: str) -> type:
        return self._find(self.types, "data type", name)

    def get_function(self, name: str) -> Callable[..., Any]:
        return self._find(self.functions, "function", name)

    def name_of_type(self, cls: type) -> str | None:
        for name, registered in self.types.items():
            if registered is cls:
                return name
        return None

    def name_of_operation(self, cls: type) -> str:
        for name, registered in self.operations.items():
            if registered is cls:
                return name
        raise SerializationError(f"operation type {cls.__name__} is not registered")

    def name_of_function(self, fn: Callable[..., Any]) -> str | None:
        for name, registered in self.functions.items():
            if registered is fn:
                return name
        return None


#: The registry of the built-in operations, data types and functions.
DEFAULT_REGISTRY = Registry()
