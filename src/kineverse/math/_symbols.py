"""Typed symbols: position, velocity, acceleration, jerk and snap of a degree of freedom.

A symbol is identified by its DoF name and its order; ``Position('a') is Position('a')``
holds everywhere in a process, and the symbol's CasADi name, ``"<dof>__<order>"`` (e.g.
``"pr2/joints/torso_lift__velocity"``), identifies it across processes. DoF names are model
paths written with ``/`` (``pr2/joints/torso_lift``), so a model path maps to a DoF name
and back without loss (:func:`dof_name`, :meth:`Symbol.path`).
"""

from __future__ import annotations

import re
import threading
from collections.abc import Sequence
from typing import ClassVar

import casadi as ca

from ..errors import SymbolError
from ._expr import Expr

__all__ = [
    "ORDER_NAMES",
    "Acceleration",
    "Jerk",
    "Position",
    "Snap",
    "Symbol",
    "Velocity",
    "dof_name",
    "symbol_from_name",
]

#: Names of the symbol orders, index = order (0 = position ... 4 = snap).
ORDER_NAMES: tuple[str, ...] = ("position", "velocity", "acceleration", "jerk", "snap")

_SPACE = re.compile(r"\s")
_lock = threading.Lock()
_by_key: dict[tuple[str, int], Symbol] = {}
_by_hash: dict[int, Symbol] = {}


def dof_name(path: str | Sequence[str]) -> str:
    """The DoF name of a model path: ``("pr2", "joints", "x")`` or ``"pr2/joints/x"``.

    Raises:
        SymbolError: for an empty path, empty parts, or parts containing ``/`` or whitespace.
    """
    parts = path.split("/") if isinstance(path, str) else [str(p) for p in path]
    if not parts or not all(parts) or any("/" in p for p in parts) or _SPACE.search("".join(parts)):
        raise SymbolError(
            f"invalid DoF path {path!r}: it needs one or more non-empty parts without '/' "
            "or whitespace, e.g. 'pr2/joints/torso_lift'"
        )
    return "/".join(parts)


class Symbol(Expr):
    """A typed scalar symbol; use the subclasses :class:`Position` ... :class:`Snap`.

    ``Symbol.of(dof, order)`` returns the symbol of a given order. Symbols are expressions,
    so they take part in arithmetic directly.
    """

    __slots__ = ("dof", "name", "order")
    ORDER: ClassVar[int] = -1
    dof: str
    order: int
    name: str

    def __new__(cls, dof: str | Sequence[str]) -> Symbol:
        if cls.ORDER < 0:
            raise SymbolError("use Position, Velocity, Acceleration, Jerk, Snap or Symbol.of")
        if type(dof) is str:  # a known name was validated when its symbol was made
            found = _by_key.get((dof, cls.ORDER))
            if found is not None:
                return found
        return _made(cls, dof_name(dof))

    def __init__(self, dof: str | Sequence[str]) -> None:  # state is set in __new__
        pass

    def __reduce__(self) -> tuple[type, tuple[str]]:
        return (type(self), (self.dof,))

    def __copy__(self) -> Symbol:
        return self

    def __deepcopy__(self, memo: dict) -> Symbol:
        return self

    @staticmethod
    def of(dof: str | Sequence[str], order: int) -> Symbol:
        """The symbol of ``dof`` at ``order`` (0 = position ... 4 = snap)."""
        if not isinstance(order, int) or not 0 <= order < len(ORDER_NAMES):
            raise SymbolError(
                f"symbol order must be 0..{len(ORDER_NAMES) - 1} "
                f"({', '.join(ORDER_NAMES)}), got {order!r}"
            )
        return _ORDER_CLASSES[order](dof)

    @property
    def path(self) -> tuple[str, ...]:
        """The model path of the DoF as a tuple of parts."""
        return tuple(self.dof.split("/"))

    def derivative(self) -> Symbol:
        """The symbol one order up (position → velocity ... jerk → snap)."""
        if self.order + 1 >= len(ORDER_NAMES):
            raise SymbolError(f"{self.name}: there is no derivative beyond snap")
        found = _by_key.get((self.dof, self.order + 1))  # dof is normalised already
        return found if found is not None else _made(_ORDER_CLASSES[self.order + 1], self.dof)

    def integral(self) -> Symbol:
        """The symbol one order down (velocity → position ...)."""
        if self.order == 0:
            raise SymbolError(f"{self.name}: there is no integral below position")
        found = _by_key.get((self.dof, self.order - 1))  # dof is normalised already
        return found if found is not None else _made(_ORDER_CLASSES[self.order - 1], self.dof)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.dof!r})"

    def __str__(self) -> str:
        return self.name


def _made(cls: type[Symbol], dof: str) -> Symbol:
    """The symbol of class ``cls`` for the valid DoF name ``dof``, made once."""
    key = (dof, cls.ORDER)
    found = _by_key.get(key)
    if found is not None:
        return found
    with _lock:
        found = _by_key.get(key)
        if found is None:
            found = object.__new__(cls)
            found.dof = dof
            found.order = cls.ORDER
            found.name = f"{dof}__{ORDER_NAMES[cls.ORDER]}"
            found.sx = ca.SX.sym(found.name)
            found.nodes = None
            found._cache = None
            _by_key[key] = found
            _by_hash[found.sx.element_hash()] = found
        return found


class Position(Symbol):
    """Position of a DoF (order 0)."""

    __slots__ = ()
    ORDER = 0


class Velocity(Symbol):
    """Velocity of a DoF (order 1)."""

    __slots__ = ()
    ORDER = 1


class Acceleration(Symbol):
    """Acceleration of a DoF (order 2)."""

    __slots__ = ()
    ORDER = 2


class Jerk(Symbol):
    """Jerk of a DoF (order 3)."""

    __slots__ = ()
    ORDER = 3


class Snap(Symbol):
    """Snap of a DoF (order 4)."""

    __slots__ = ()
    ORDER = 4


_ORDER_CLASSES: tuple[type[Symbol], ...] = (Position, Velocity, Acceleration, Jerk, Snap)


def symbol_from_name(name: str) -> Symbol:
    """Parse a symbol name ``"<dof>__<order>"`` back into its typed symbol.

    Raises:
        SymbolError: if the name does not end in ``__position`` ... ``__snap``.
    """
    dof, sep, order = name.rpartition("__")
    if not sep or order not in ORDER_NAMES:
        raise SymbolError(
            f"{name!r} is not a typed symbol name; expected '<dof>__<order>' with order one "
            f"of {', '.join(ORDER_NAMES)}"
        )
    return Symbol.of(dof, ORDER_NAMES.index(order))


def known_symbol(name: str) -> Symbol | None:
    """The typed symbol named ``name`` if this process has made it, else None; makes no
    symbol (symbols live as long as the process: names from the network must not add
    any that no model uses).

    Raises:
        SymbolError: as :func:`symbol_from_name`, if ``name`` is not a typed symbol name.
    """
    dof, sep, order = name.rpartition("__")
    if not sep or order not in ORDER_NAMES:
        symbol_from_name(name)  # raises, naming the expected form
    return _by_key.get((dof, ORDER_NAMES.index(order)))


def symbol_from_sx(sx: ca.SX) -> Symbol | None:
    """The typed symbol whose CasADi symbol is ``sx`` (a scalar symbolic SX), or None."""
    return _by_hash.get(sx.element_hash())
