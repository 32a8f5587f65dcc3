"""Compilation of expressions into fast numeric functions.

``compile(outputs, args)`` turns any collection of expressions — a scalar, a vector, a stack
of 4×4 poses, the matrices of a QP — into one callable with an explicit argument order.
All outputs are computed by one CasADi function writing into one flat buffer; the numpy
results are views of it, so a call costs one evaluation and no per-output conversion.

Two backends:

* ``"casadi"``: CasADi's SX virtual machine (no compiler needed);
* ``"c"``: CasADi C code generation compiled with the system C compiler into a shared
  library, cached on disk by the hash of the generated source; when no compiler works the
  interpreted form is used and a :class:`RuntimeWarning` says why.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np

from ..errors import CompileError
from ._codegen import build_library, load_library
from ._expr import Expr
from ._gradient import free_symbols
from ._layout import finisher, flatten_outputs, whole_shape
from ._symbols import Symbol

__all__ = ["CompiledFunction", "compile"]

Backend = Literal["casadi", "c"]
_CHUNK = 64  # configurations per mapped CasADi call in the interpreted batch path


class CompiledFunction:
    """A compiled set of expressions; call with a vector of argument values.

    ``f(x)`` takes a 1-D array ordered like :attr:`args` (or a mapping symbol → value) and
    returns the outputs in the structure they were given: one array for one expression, a
    stacked array ``(k, ...)`` for a sequence, a dict of arrays for a dict. Matrices come
    out with their shape, column vectors as 1-D arrays, scalars as 0-d arrays.
    ``f.batch(X)`` evaluates N configurations (rows of X) at once and prepends N.

    A CompiledFunction reuses scratch memory and is not safe to call from several threads
    at once; compile one per thread.
    """

    def __init__(
        self,
        exprs: list[Expr],
        layout: Any,
        args: tuple[Symbol, ...],
        backend: Backend,
        function: ca.Function,
        library: Path | None,
    ) -> None:
        self.args = args
        self.backend: Backend = backend
        self.library = library
        self._function = function
        self._layout = layout
        self._shapes = [e.shape for e in exprs]
        self._offsets = np.cumsum([0] + [r * c for r, c in self._shapes]).tolist()
        self.n_out = self._offsets[-1]
        self._arg_shape = (len(args),)
        self._finish = finisher(layout, self._shapes, self._offsets, self.n_out)
        self._whole_shape = whole_shape(layout, self._shapes)
        self._bind()

    # -- backends --------------------------------------------------------------------------------
    def _bind(self) -> None:
        # Persistent argument/result buffers: a call copies in, runs, copies out.
        self._in = np.zeros(len(self.args))
        self._out = np.zeros(self.n_out)
        self._fast: Any = None
        if self.library is not None:
            lib, self._fast = load_library(self.library)
            self._work = np.zeros(max(1, self._function.sz_w() + 8))
            self._lib = lib
            self._c_batch = lib.kv_eval_batch
            self._run = functools.partial(
                lib.kv_eval, self._in.ctypes.data, self._out.ctypes.data, self._work.ctypes.data
            )
        else:
            buffer, self._run = self._function.buffer()
            # CasADi's stubs list (pointer, size); at run time one buffer object is passed
            buffer.set_arg(0, memoryview(self._in))  # type: ignore[call-arg,arg-type]
            buffer.set_res(0, memoryview(self._out))  # type: ignore[call-arg,arg-type]
            self._buffer = buffer
            self._maps: dict[int, tuple[Any, Any]] = {}

    def _batch_into(self, xs: np.ndarray, out: np.ndarray) -> None:
        n = xs.shape[0]
        if self.library is not None:
            self._c_batch(xs.ctypes.data, out.ctypes.data, n, self._work.ctypes.data)
            return
        done = 0
        while done < n:
            size = _CHUNK if n - done >= _CHUNK else n - done
            buf, ev = self._map(size)
            buf.set_arg(0, memoryview(xs[done : done + size]))  # type: ignore[arg-type]
            buf.set_res(0, memoryview(out[done : done + size]))  # type: ignore[arg-type]
            ev()
            done += size

    def _map(self, size: int) -> tuple[Any, Any]:
        found = self._maps.get(size)
        if found is None:
            found = self._maps[size] = self._function.map(size).buffer()
        return found

    # -- calling ---------------------------------------------------------------------------------
    def _vector(self, x: Any) -> np.ndarray:
        if isinstance(x, Mapping):
            missing = [s.name for s in self.args if s not in x]
            if missing:
                raise CompileError(
                    f"no value given for {', '.join(missing)}", missing=tuple(missing)
                )
            x = [x[s] for s in self.args]
        vec = np.ascontiguousarray(x, dtype=float)
        if vec.shape != (len(self.args),):
            raise CompileError(
                f"expected {len(self.args)} argument values ordered like .args, got shape "
                f"{vec.shape}"
            )
        return vec

    def __call__(self, x: Any = ()) -> Any:
        if self._fast is not None and self._whole_shape is not None:
            try:  # the C entry point reads float64 buffers directly
                return self._fast(x, self._whole_shape)
            except TypeError:
                pass  # not a float64 vector of the right length: convert below
        if type(x) is np.ndarray and x.shape == self._arg_shape:
            np.copyto(self._in, x)
        else:
            self._in[:] = self._vector(x)
        self._run()
        if self._whole_shape is not None:  # one array covering the whole buffer
            return self._out.reshape(self._whole_shape).copy()
        return self._finish(self._out.copy(), ())

    def batch(self, xs: Any, *, out: np.ndarray | None = None) -> Any:
        """Evaluate N configurations, the rows of ``xs`` (N × len(args)), in one call.

        ``out`` (float64, C-contiguous, N × :attr:`n_out`) is filled instead of a new
        array; reusing it saves the page faults of a fresh large allocation.
        """
        arr = np.ascontiguousarray(xs, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != len(self.args):
            raise CompileError(
                f"batch expects an array of shape (N, {len(self.args)}), got {arr.shape}"
            )
        if out is None:
            out = np.empty((arr.shape[0], self.n_out))
        elif (
            out.dtype != np.float64
            or not out.flags.c_contiguous
            or out.shape != (arr.shape[0], self.n_out)
        ):
            raise CompileError(
                f"out must be a C-contiguous float64 array of shape ({arr.shape[0]}, {self.n_out})"
            )
        if arr.shape[0]:
            self._batch_into(arr, out)
        return self._finish(out, (arr.shape[0],))

    def __repr__(self) -> str:
        return (
            f"CompiledFunction({len(self.args)} args, {self.n_out} outputs, "
            f"backend={self.backend!r})"
        )


def compile(
    outputs: Any,
    args: Sequence[Symbol],
    *,
    backend: Backend = "casadi",
    name: str = "kv_function",
) -> CompiledFunction:
    """Compile expressions into one numeric function of the symbols ``args``, in that order.

    Args:
        outputs: an expression, a sequence of same-shaped expressions (returned stacked), or
            a dict of those (returned as a dict).
        args: the argument order; every free symbol of the outputs must be in it.
        backend: ``"casadi"`` (interpreted) or ``"c"`` (generated C, cached on disk).
        name: a name for the generated function (diagnostics only).

    Raises:
        CompileError: if a free symbol is missing from ``args`` (named in the message), an
            argument is not a typed symbol or appears twice, or the outputs are malformed.
    """
    exprs, layout = flatten_outputs(outputs)
    args = tuple(args)
    for a in args:
        if not isinstance(a, Symbol):
            raise CompileError(f"arguments must be typed symbols, got {a!r}")
    if len(set(args)) != len(args):
        dupes = sorted({a.name for a in args if args.count(a) > 1})
        raise CompileError(f"arguments appear more than once: {', '.join(dupes)}")
    needed: set[Symbol] = set()
    for e in exprs:
        needed |= free_symbols(e)
    missing = sorted(s.name for s in needed - set(args))
    if missing:
        raise CompileError(
            f"the argument list lacks the free symbols {', '.join(missing)}; add them to args",
            missing=tuple(missing),
        )
    # row-major flattening of every output, concatenated into one dense column
    flat = [ca.densify(ca.vec(e.value_sx.T)) for e in exprs]
    x = ca.vertcat(*[a.sx for a in args]) if args else ca.SX(0, 1)
    out = ca.vertcat(*flat) if flat else ca.SX(0, 1)
    function = ca.Function(name, [x], [out], ["x"], ["y"])
    library = None
    if backend == "c":
        library = build_library(function)
        if library is None:
            backend = "casadi"
    elif backend != "casadi":
        raise CompileError(f"unknown backend {backend!r}; choose 'casadi' or 'c'")
    return CompiledFunction(exprs, layout, args, backend, function, library)
