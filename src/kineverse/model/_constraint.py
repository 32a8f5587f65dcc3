"""Constraints ``lower ≤ expr ≤ upper`` and the index from symbols to constraints.

A constraint is named by the path it is stored at in the data tree; the model indexes
every :class:`Constraint` stored anywhere, so creating and removing constraints are just
operations that write and remove values.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import math as km
from ..errors import ShapeError
from ..math._expr import as_expr
from ._path import Path
from ._registry import DEFAULT_REGISTRY
from ._tree import find_instances

__all__ = ["Constraint", "ConstraintIndex", "find_constraints"]


@dataclass(frozen=True, eq=False)
class Constraint:
    """``lower ≤ expr ≤ upper``; each part a number or an expression, stored as an Expr.

    Equality: lower = upper.
    """

    lower: km.ExprLike
    upper: km.ExprLike
    expr: km.ExprLike

    def __post_init__(self) -> None:
        for name, raw in (("lower", self.lower), ("upper", self.upper), ("expr", self.expr)):
            value = as_expr(raw)
            if type(raw) is not float and not isinstance(raw, km.Symbol) and value.sx.numel() != 1:
                raise ShapeError(f"constraint {name} must be a scalar, got {value.shape}")
            object.__setattr__(self, name, value)

    @property
    def symbols(self) -> frozenset[km.Symbol]:
        """The typed symbols of all three parts."""
        found = self.__dict__.get("_symbols")
        if found is None:  # the parts are immutable: computed once (the index asks often)
            found = (
                km.free_symbols(self.lower)
                | km.free_symbols(self.upper)
                | km.free_symbols(self.expr)
            )
            object.__setattr__(self, "_symbols", found)
        return found

    def __repr__(self) -> str:
        return f"Constraint({self.lower}, {self.upper}, {self.expr})"


DEFAULT_REGISTRY.add_type(Constraint)


def find_constraints(value: Any, path: Path) -> Iterator[tuple[Path, Constraint]]:
    """Every constraint stored at or below ``path`` in ``value``."""
    return find_instances(value, path, Constraint)


class ConstraintIndex:
    """Constraints by path and by the symbols they mention."""

    def __init__(self) -> None:
        self._by_path: dict[Path, Constraint] = {}
        self._by_symbol: dict[km.Symbol, set[Path]] = {}

    def __len__(self) -> int:
        return len(self._by_path)

    def __contains__(self, path: object) -> bool:
        return path in self._by_path

    def items(self) -> Iterable[tuple[Path, Constraint]]:
        return self._by_path.items()

    def get(self, path: Path) -> Constraint | None:
        return self._by_path.get(path)

    def add(self, path: Path, constraint: Constraint) -> None:
        self.discard(path)
        self._by_path[path] = constraint
        for s in constraint.symbols:
            self._by_symbol.setdefault(s, set()).add(path)

    def discard(self, path: Path) -> Constraint | None:
        old = self._by_path.pop(path, None)
        if old is not None:
            for s in old.symbols:
                paths = self._by_symbol.get(s)
                if paths is not None:
                    paths.discard(path)
                    if not paths:
                        del self._by_symbol[s]
        return old

    def affecting(self, symbols: Iterable[km.Symbol]) -> dict[Path, Constraint]:
        """The constraints whose lower, upper or expr mention any of ``symbols``."""
        found: set[Path] = set()
        for s in symbols:
            found |= self._by_symbol.get(s, set())
        return {p: self._by_path[p] for p in sorted(found, key=str)}

    def bounds(self, symbol: km.Symbol) -> tuple[float, float]:
        """The tightest constant bounds ``(lo, hi)`` of ``symbol`` itself.

        Only constraints whose expr is exactly the symbol and whose bounds are constants
        count; without any, the bounds are (−inf, inf).
        """
        lo, hi = -np.inf, np.inf
        for path in self._by_symbol.get(symbol, ()):
            c = self._by_path[path]
            expr, lower, upper = km.as_expr(c.expr), km.as_expr(c.lower), km.as_expr(c.upper)
            if expr.nodes or not expr.sx.is_symbolic():
                continue
            if expr.sx.element_hash() != symbol.sx.element_hash():
                continue
            if lower.is_constant:
                lo = max(lo, float(lower))
            if upper.is_constant:
                hi = min(hi, float(upper))
        return lo, hi

    def apply_changes(self, changes: Mapping[Path, Constraint | None]) -> None:
        """Apply (path → new constraint or None for removed) changes."""
        for path, constraint in changes.items():
            if constraint is None:
                self.discard(path)
            else:
                self.add(path, constraint)
