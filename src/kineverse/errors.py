"""The exception hierarchy of Kineverse.

Every error raised on purpose by Kineverse derives from :class:`KineverseError`, so callers
can catch the whole family at once. Messages name the symbol, path, tag or file at fault
and, where it helps, list the valid choices.
"""

from __future__ import annotations

__all__ = [
    "CompileError",
    "EstimationError",
    "ExpressionError",
    "GeometryError",
    "HistoryError",
    "KineverseError",
    "LimitError",
    "MissingExtraError",
    "OperationError",
    "PathError",
    "QPError",
    "SerializationError",
    "ShapeError",
    "SymbolError",
    "TrackerError",
    "UrdfError",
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


class PathError(KineverseError, KeyError):
    """A path is malformed, or names nothing in the data tree (or a container that cannot
    hold the member asked for)."""

    def __init__(self, message: str, *, path: object = None) -> None:
        super().__init__(message)
        #: The path at fault.
        self.path = path

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class OperationError(KineverseError, ValueError):
    """An operation is malformed or failed when it ran; names the operation type and tag."""


class HistoryError(KineverseError):
    """A change of the operation history was rejected; the model is unchanged.

    Attributes name what was at fault where known: the ``tag`` of the operation, the
    ``path`` it could not read or write, and the ``cause`` exception.
    """

    def __init__(
        self,
        message: str,
        *,
        tag: str | None = None,
        path: object = None,
        cause: BaseException | None = None,
    ) -> None:
        super().__init__(message)
        self.tag = tag
        self.path = path
        self.cause = cause


class LimitError(KineverseError, ValueError):
    """An input exceeds a resource limit (size of a number, an array, a document, the time
    of a batch): ``limit`` names the limit, ``value`` is what the input asked for."""

    def __init__(self, message: str, *, limit: str, value: object = None) -> None:
        super().__init__(message)
        self.limit = limit
        self.value = value


class MissingExtraError(KineverseError, ImportError):
    """An optional dependency is not installed: ``extra`` is the pip extra that provides it,
    ``modules`` the modules that are missing."""

    def __init__(self, message: str, *, extra: str, modules: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.extra = extra
        self.modules = modules


class GeometryError(KineverseError, ValueError):
    """A geometric primitive or mesh is invalid (non-positive size, missing file, ...)."""


class UrdfError(KineverseError, ValueError):
    """A URDF document is malformed or cannot be expressed; names the element at fault.

    ``element`` is a short description such as ``"joint 'elbow'"`` or ``"link 'base'"``.
    """

    def __init__(self, message: str, *, element: str | None = None) -> None:
        super().__init__(message)
        self.element = element


class QPError(KineverseError):
    """A QP could not be solved: ``status`` is the solver's exit flag, ``rows`` the names
    of the constraints at fault (bounds that cross, where known)."""

    def __init__(
        self, message: str, *, status: int | None = None, rows: tuple[str, ...] = ()
    ) -> None:
        super().__init__(message)
        self.status = status
        self.rows = rows


class TrackerError(KineverseError, ValueError):
    """A configuration tracker cannot be built or cannot take an observation: an unknown
    frame, a pose that is not a rigid transform (NaN, wrong shape, rotation not
    orthonormal). ``frame`` names the frame at fault; the estimate is left as it was."""

    def __init__(self, message: str, *, frame: str | None = None) -> None:
        super().__init__(message)
        #: The frame path at fault, where there is one.
        self.frame = frame


class EstimationError(KineverseError, ValueError):
    """Observations cannot be used to estimate an articulation model (too few, NaN, not
    rigid transforms, unequal lengths, timestamps not increasing), or a learned edge is not
    identifiable where a joint is needed. ``part`` names the observed part (or pair) at
    fault."""

    def __init__(self, message: str, *, part: str | None = None) -> None:
        super().__init__(message)
        #: The part (``"a"``) or pair (``"a -> b"``) at fault, where there is one.
        self.part = part
