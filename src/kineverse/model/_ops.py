"""The basic operations: set, create and remove values, apply a function, constraints."""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .. import math as km
from ..errors import OperationError, SerializationError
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


@operation_type
@dataclass(frozen=True)
class Create(Set):
    """Create ``value`` at ``path``; the path must not exist yet at this point."""

    def check(self, lookup: Callable[[Path], Any]) -> None:
        if lookup(Path(self.path)) is not MISSING:
            raise OperationError(f"cannot create {self.path}: it already exists")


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


_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "add": operator.add,
    "sub": operator.sub,
    "mul": operator.mul,
    "truediv": operator.truediv,
    "pow": operator.pow,
    "neg": operator.neg,
    "matmul": operator.matmul,
    "identity": lambda x: x,
    **{
        n: getattr(km, n)
        for n in ("sin", "cos", "tan", "exp", "log", "sqrt", "atan2", "minimum", "maximum")
    },
}
for _name, _fn in _FUNCTIONS.items():
    DEFAULT_REGISTRY.add_function(_fn, _name)
