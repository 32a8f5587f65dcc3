"""The basic operations: set, create and remove values, apply a function, constraints."""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import math as km
from ..errors import LimitError, OperationError, SerializationError
from ._constraint import Constraint
from ._operation import Operation, Output, operation_type
from ._path import Path
from ._registry import DEFAULT_REGISTRY
from ._tree import MISSING

__all__ = ["Apply", "Create", "Remove", "RemoveConstraint", "Set", "SetConstraint"]


@operation_type
@dataclass(frozen=True)
class Set(Operation):
    """Write a constant ``value`` at ``path`` (creating or replacing it)."""

    path: Output
    value: Any

    def compute(self) -> Any:
        return self.value

    # Set and Create read nothing and write ``path`` (URDF loading creates 20k values):
    # answered without the generic field analysis; subclasses may add fields
    def reads(self) -> tuple[Path, ...]:
        return () if type(self) in _PLAIN else super().reads()

    def writes(self) -> tuple[Path, ...]:
        return (self.path,) if type(self) in _PLAIN else super().writes()  # type: ignore[return-value]

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        if type(self) in _PLAIN:
            return {self.path: self.value}  # type: ignore[dict-item]
        return super().run(inputs)


@operation_type
@dataclass(frozen=True)
class Create(Set):
    """Create ``value`` at ``path``; the path must not exist yet at this point."""

    def check(self, lookup: Callable[[Path], Any]) -> None:
        if lookup(self.path) is not MISSING:  # type: ignore[arg-type]
            raise OperationError(f"cannot create {self.path}: it already exists")


_PLAIN = (Set, Create)


@operation_type
@dataclass(frozen=True)
class Remove(Operation):
    """Remove the value at ``path`` (and everything below it)."""

    path: Output

    def compute(self) -> Any:
        return MISSING

    def check(self, lookup: Callable[[Path], Any]) -> None:
        if lookup(Path(self.path)) is MISSING:
            raise OperationError(f"cannot remove {self.path}: nothing is there")


def _split(args: tuple[Any, ...]) -> tuple[Path, ...]:
    return tuple(a for a in args if isinstance(a, Path))


def _resolve(value: Any, inputs: Mapping[Path, Any]) -> Any:
    return inputs[value] if isinstance(value, Path) else value


@operation_type
@dataclass(frozen=True)
class Apply(Operation):
    """``out = fn(*args)`` where ``fn`` names a function of the default registry
    (``add sub mul truediv pow neg matmul identity sin cos tan exp log sqrt atan2 minimum
    maximum`` and whatever ``DEFAULT_REGISTRY.add_function`` added) and every ``Path``
    among ``args`` is read from the model (other args are constants)."""

    out: Output
    fn: str
    args: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "args", tuple(self.args))
        try:
            DEFAULT_REGISTRY.get_function(self.fn)
        except SerializationError as exc:
            raise OperationError(f"Apply: {exc}") from None

    def reads(self) -> tuple[Path, ...]:
        return _split(self.args)

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        fn = DEFAULT_REGISTRY.get_function(self.fn)
        return {Path(self.out): fn(*(_resolve(a, inputs) for a in self.args))}


@operation_type
@dataclass(frozen=True)
class SetConstraint(Operation):
    """Store ``Constraint(lower, upper, expr)`` at ``path``; parts given as a ``Path`` are
    read from the model, the others are constants."""

    path: Output
    lower: Any
    upper: Any
    expr: Any

    def reads(self) -> tuple[Path, ...]:
        return _split((self.lower, self.upper, self.expr))

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        return {
            Path(self.path): Constraint(
                _resolve(self.lower, inputs),
                _resolve(self.upper, inputs),
                _resolve(self.expr, inputs),
            )
        }


@operation_type
@dataclass(frozen=True)
class RemoveConstraint(Remove):
    """Remove the constraint stored at ``path``."""

    def check(self, lookup: Callable[[Path], Any]) -> None:
        if not isinstance(lookup(Path(self.path)), Constraint):
            raise OperationError(f"cannot remove constraint {self.path}: there is none")


#: Integer results of ``Apply`` functions fit 64 bits (what the wire and the file formats
#: carry); a bigger one is refused with a LimitError before it is computed.
INT_BITS = 64


def _elements(shape: tuple[int, ...]) -> int:
    n = 1
    for k in shape:
        n *= int(k)
    return n


def _check_size(name: str, args: tuple[Any, ...]) -> None:
    """Refuse what would take too long or too much memory, before computing it: integer
    results beyond :data:`INT_BITS`, arrays beyond ``MAX_ELEMENTS`` numbers."""
    ints = [a for a in args if isinstance(a, int) and not isinstance(a, bool)]
    if name == "pow" and len(ints) == 2 and ints[1] > 0:
        bits = (ints[0].bit_length() - 1) * ints[1] if abs(ints[0]) > 1 else 0
        if bits >= INT_BITS:
            raise LimitError(
                f"pow({ints[0]}, {ints[1]}) has about {bits} bits, more than int_bits = "
                f"{INT_BITS}; use floats",
                limit="int_bits",
                value=bits,
            )
    shapes = [tuple(a.shape) for a in args if hasattr(a, "shape")]
    if not shapes:
        return
    if name == "matmul" and len(shapes) == 2 and shapes[0] and shapes[1]:
        count = _elements(shapes[0][:-1]) * _elements(shapes[1][1:])
    else:
        try:
            count = _elements(np.broadcast_shapes(*shapes))
        except ValueError:
            return  # shapes that do not fit: the function itself says so
    if count > km.MAX_ELEMENTS:
        raise LimitError(
            f"{name} would make {count} elements, more than MAX_ELEMENTS = {km.MAX_ELEMENTS}",
            limit="MAX_ELEMENTS",
            value=count,
        )


def _checked(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def run(*args: Any) -> Any:
        _check_size(name, args)
        out = fn(*args)
        if isinstance(out, int) and out.bit_length() >= INT_BITS:
            raise LimitError(
                f"{name} gives an integer of {out.bit_length()} bits, more than int_bits = "
                f"{INT_BITS}; use floats",
                limit="int_bits",
                value=out.bit_length(),
            )
        return out

    run.__name__ = run.__qualname__ = name
    return run


_FUNCTIONS: dict[str, Callable[..., Any]] = {
    **{
        n: _checked(n, getattr(operator, n))
        for n in ("add", "sub", "mul", "truediv", "pow", "neg", "matmul")
    },
    "identity": lambda x: x,
    **{
        n: getattr(km, n)
        for n in ("sin", "cos", "tan", "exp", "log", "sqrt", "atan2", "minimum", "maximum")
    },
}
for _name, _fn in _FUNCTIONS.items():
    DEFAULT_REGISTRY.add_function(_fn, _name)
