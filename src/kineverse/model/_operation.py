"""Operations: pure functions from the values at some paths to the values at others.

An operation declares what it reads and writes before it runs. The two ways to define one:

A frozen dataclass whose ``Input`` fields are the paths it reads, whose ``Output`` fields
are the paths it writes, and whose other fields are constants::

    @operation_type
    @dataclass(frozen=True)
    class Scale(Operation):
        out: Output
        x: Input
        factor: float = 2.0

        def compute(self, x):          # the values at the Input fields, by field name
            return x * self.factor     # one Output: its value; several: {field: value}

or a decorated function (its ``Input`` parameters are read, ``outputs`` name the written
paths, which come first when instantiating)::

    @operation(outputs="out")
    def scale(x: Input, factor: float = 2.0):
        return x * factor

    scale("y", x="x", factor=3.0)       # reads x, writes y
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Callable, Mapping
from typing import Annotated, Any, ClassVar, get_origin

from ..errors import OperationError
from ._path import Path, PathLike
from ._registry import DEFAULT_REGISTRY, Registry

__all__ = ["Input", "Inputs", "Operation", "Output", "operation", "operation_type"]


class _Role:
    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name


#: Annotation: a path the operation reads (the field holds the Path; compute() its value).
Input = Annotated[PathLike, _Role("input")]
#: Annotation: a path the operation writes.
Output = Annotated[PathLike, _Role("output")]
#: Annotation: a tuple of paths the operation reads.
Inputs = Annotated[tuple[PathLike, ...], _Role("inputs")]


def _kind(hint: Any) -> str:
    if get_origin(hint) is Annotated:
        for meta in hint.__metadata__:
            if isinstance(meta, _Role):
                return meta.name
    return "param"


class Operation:
    """Base of all operations.

    Subclasses are frozen dataclasses (see the module docs) or override :meth:`reads`,
    :meth:`writes` and :meth:`run` directly. An operation must be a pure function of what
    it reads: the history re-runs it only when those values change.
    """

    _field_kinds: ClassVar[dict[str, str]] = {}
    _output_names: ClassVar[list[str]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._field_kinds = {}  # filled lazily once the dataclass decorator has run

    # -- declared dependencies ---------------------------------------------------------------
    @classmethod
    def _kinds(cls) -> dict[str, str]:
        if not cls._field_kinds and dataclasses.is_dataclass(cls):
            hints = typing.get_type_hints(cls, include_extras=True)
            cls._field_kinds = {f.name: _kind(hints.get(f.name)) for f in dataclasses.fields(cls)}
        return cls._field_kinds

    @classmethod
    def _outputs(cls) -> list[str]:
        found = cls.__dict__.get("_output_names")
        if found is None:
            found = [n for n, k in cls._kinds().items() if k == "output"]
            if cls._field_kinds:  # known (a dataclass): keep
                cls._output_names = found
        return found

    def __post_init__(self) -> None:
        for name, kind in self._kinds().items():
            value = getattr(self, name)
            try:
                if kind in ("input", "output"):
                    object.__setattr__(self, name, Path(value))
                elif kind == "inputs":
                    object.__setattr__(self, name, tuple(Path(v) for v in value))
            except Exception as exc:
                raise OperationError(
                    f"{type(self).__name__}.{name}: {value!r} is not a valid path ({exc})"
                ) from exc

    def reads(self) -> tuple[Path, ...]:
        """The paths this operation reads, in a stable order."""
        try:
            return self.__dict__["_reads"]
        except (KeyError, AttributeError):
            pass
        out: list[Path] = []
        for name, kind in self._kinds().items():
            if kind == "input":
                out.append(getattr(self, name))
            elif kind == "inputs":
                out.extend(getattr(self, name))
        return self._declared("_reads", tuple(out))

    def writes(self) -> tuple[Path, ...]:
        """The paths this operation writes."""
        try:
            return self.__dict__["_writes"]
        except (KeyError, AttributeError):
            pass
        outputs = tuple(getattr(self, n) for n, k in self._kinds().items() if k == "output")
        return self._declared("_writes", outputs)

    def _declared(self, key: str, value: tuple[Path, ...]) -> tuple[Path, ...]:
        """Keep ``reads()``/``writes()`` (an operation is immutable) where possible."""
        cache = getattr(self, "__dict__", None)
        if cache is not None:
            cache[key] = value
        return value

    # -- running ---------------------------------------------------------------------------------
    def compute(self, *args: Any, **values: Any) -> Any:
        """The dataclass form: receives the read values by field name."""
        raise NotImplementedError(f"{type(self).__name__} must implement compute() or run()")

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        """Values for every written path (``MISSING`` removes a path), from the read values."""
        kinds = self._kinds()
        values = {}
        for name, kind in kinds.items():
            if kind == "input":
                values[name] = inputs[getattr(self, name)]
            elif kind == "inputs":
                values[name] = tuple(inputs[p] for p in getattr(self, name))
        result = self.compute(**values)
        outputs = type(self)._outputs()
        if len(outputs) == 1 and not (isinstance(result, dict) and set(result) == set(outputs)):
            return {getattr(self, outputs[0]): result}
        if not isinstance(result, dict) or set(result) != set(outputs):
            raise OperationError(
                f"{type(self).__name__}.compute must return a dict with the keys "
                f"{sorted(outputs)}, got {result!r:.200}"
            )
        return {getattr(self, name): result[name] for name in outputs}

    def check(self, lookup: Callable[[Path], Any]) -> None:
        """Preconditions on the state the operation is applied to (default: none).

        Called whenever the operation is applied, also when its result is reused, with a
        function returning the value at a path (or ``MISSING``). Raise OperationError.
        """

    # -- persistence -----------------------------------------------------------------------------
    def params(self) -> dict[str, Any]:
        """The constructor arguments that recreate this operation."""
        if dataclasses.is_dataclass(self):
            return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        raise NotImplementedError(f"{type(self).__name__} must implement params()")

    def describe(self) -> str:
        """A one-line human-readable summary."""
        return f"{type(self).__name__}({', '.join(f'{k}={v}' for k, v in self.params().items())})"


def operation_type(
    cls: type | None = None, *, name: str | None = None, registry: Registry = DEFAULT_REGISTRY
) -> Any:
    """Class decorator: register an Operation subclass under ``name`` (default: its name)."""

    def register(c: type) -> type:
        if not issubclass(c, Operation):
            raise TypeError(f"{c.__name__} must subclass kineverse.model.Operation")
        return registry.add_operation(c, name)

    return register(cls) if cls is not None else register


def operation(
    outputs: str | tuple[str, ...],
    *,
    name: str | None = None,
    registry: Registry = DEFAULT_REGISTRY,
) -> Callable[[Callable[..., Any]], type]:
    """Function decorator: turn ``fn`` into a registered operation type.

    Parameters annotated :data:`Input` (or :data:`Inputs`) are read paths; their values are
    passed in. ``outputs`` names the written paths, which become the first fields. The
    function returns the value for a single output or a dict by output name.
    """
    outs = (outputs,) if isinstance(outputs, str) else tuple(outputs)

    def make(fn: Callable[..., Any]) -> type:
        hints = typing.get_type_hints(fn, include_extras=True)
        fields: list[Any] = [(o, Output) for o in outs]
        for pname, param in inspect.signature(fn).parameters.items():
            hint = hints.get(pname, Any)
            if param.default is inspect.Parameter.empty:
                fields.append((pname, hint))
            else:
                fields.append((pname, hint, dataclasses.field(default=param.default)))
        inputs = [p for p in inspect.signature(fn).parameters if _kind(hints.get(p)) != "param"]
        consts = [p for p in inspect.signature(fn).parameters if p not in inputs]

        def compute(self: Operation, **values: Any) -> Any:
            return fn(**values, **{c: getattr(self, c) for c in consts})

        cls = dataclasses.make_dataclass(
            name or fn.__name__,
            fields,
            bases=(Operation,),
            frozen=True,
            namespace={"compute": compute, "__doc__": fn.__doc__, "__module__": fn.__module__},
        )
        return operation_type(cls, name=name, registry=registry)

    return make
