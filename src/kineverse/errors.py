"""The exception hierarchy of Kineverse.

Every error raised on purpose by Kineverse derives from :class:`KineverseError`, so callers
can catch the whole family at once. Messages name the symbol, path, tag or file at fault
and, where it helps, list the valid choices.
"""

from __future__ import annotations

__all__ = [
    "CompileError",
    "ExpressionError",
    "KineverseError",
    "SerializationError",
    "ShapeError",
    "SymbolError",
]


class KineverseError(Exception):
    """Root of all errors raised by Kineverse."""


class SymbolError(KineverseError, ValueError):
    """A typed symbol cannot be created, derived or recognised.

    Raised for invalid DoF names, derivatives beyond snap, integrals below position and
    free symbols of an expression that are not Kineverse typed symbols.
    """


class ExpressionError(KineverseError, ValueError):
    """An expression cannot be built or used the way it was asked for."""


class ShapeError(ExpressionError):
    """The shapes of the operands of an operation do not fit together."""


class CompileError(KineverseError):
    """Expressions cannot be compiled with the given argument list or backend."""

    def __init__(self, message: str, *, missing: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        #: Names of the free symbols that the argument list lacks, if that was the fault.
        self.missing = missing


class SerializationError(KineverseError, ValueError):
    """A serialized document is malformed; the message says where and what is wrong."""
