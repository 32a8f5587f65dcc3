"""How a collection of compiled outputs lies in one flat buffer: the outputs (an
expression, a stack of same-shaped ones, a dict of those) flattened with a layout, and
the layout's cuts that give the user's structure back as views of the buffer."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import CompileError
from ._expr import Expr, as_expr

__all__ = ["finisher", "flatten_outputs", "whole_shape"]


def flatten_outputs(outputs: Any) -> tuple[list[Expr], Any]:
    """Normalise outputs into a list of Exprs and a layout that rebuilds the structure."""
    if isinstance(outputs, Mapping):
        exprs: list[Expr] = []
        layout = {}
        for key, value in outputs.items():
            sub, sub_layout = flatten_outputs(value)
            layout[key] = (len(exprs), sub_layout)
            exprs.extend(sub)
        return exprs, ("dict", layout)
    if isinstance(outputs, (list, tuple)):
        exprs = [as_expr(o) for o in outputs]
        shapes = {e.shape for e in exprs}
        if len(shapes) > 1:
            raise CompileError(
                f"a sequence of outputs is returned stacked, so its expressions must share "
                f"one shape; got {sorted(shapes)}. Pass a dict for outputs of different shapes"
            )
        return exprs, ("stack", len(exprs))
    return [as_expr(outputs)], ("single", None)


def whole_shape(layout: Any, shapes: list[tuple[int, int]]) -> tuple[int, ...] | None:
    """The result shape when the outputs are one array over the whole buffer, else None."""
    kind, info = layout
    if kind == "single":
        return _out_shape(shapes[0])
    if kind == "stack" and info:
        return (info, *_out_shape(shapes[0]))
    return None


def _out_shape(shape: tuple[int, int]) -> tuple[int, ...]:
    rows, cols = shape
    if (rows, cols) == (1, 1):
        return ()
    if cols == 1:
        return (rows,)
    return (rows, cols)


def finisher(
    layout: Any, shapes: list[tuple[int, int]], offsets: list[int], n_out: int
) -> Callable[[np.ndarray, tuple[int, ...]], Any]:
    """``finish(flat, lead)``: the flat output buffer (with leading batch dimensions
    ``lead``) cut into the structure ``layout`` describes; the cuts are planned once."""

    def part(layout: Any, start: int) -> Any:
        kind, info = layout
        if kind == "single":
            return (offsets[start], offsets[start + 1], _out_shape(shapes[start]))
        if kind == "stack":
            inner = _out_shape(shapes[start]) if info else (0,)
            return (offsets[start], offsets[start + info], (info, *inner))
        return {key: part(sub, start + off) for key, (off, sub) in info.items()}

    plan = part(layout, 0)
    if isinstance(plan, tuple):
        lo, hi, shape = plan
        whole = lo == 0 and hi == n_out

        def finish(flat: np.ndarray, lead: tuple[int, ...]) -> Any:
            return (flat if whole else flat[..., lo:hi]).reshape(lead + shape)

        return finish

    def finish_tree(flat: np.ndarray, lead: tuple[int, ...], node: Any = plan) -> Any:
        if isinstance(node, tuple):
            lo, hi, shape = node
            return flat[..., lo:hi].reshape(lead + shape)
        return {key: finish_tree(flat, lead, sub) for key, sub in node.items()}

    return finish_tree
