"""Numeric helpers shared by the tests."""

from __future__ import annotations

import numpy as np

import kineverse.math as km


def evaluate(expr, values: dict) -> np.ndarray:
    """Value of ``expr`` at ``values`` (symbol → number), as a 2-D array."""
    e = km.as_expr(expr)
    args = sorted(km.free_symbols(e) | set(values), key=lambda s: s.name)
    missing = [s.name for s in args if s not in values]
    assert not missing, f"no value for {missing}"
    f = km.compile(e, args)
    return np.asarray(f(np.array([values[s] for s in args]))).reshape(e.shape)


def gradient_values(expr, values: dict) -> dict:
    """{key name: value of ∇expr[key]} at ``values``."""
    return {k.name: evaluate(v, values) for k, v in km.gradient(expr).items()}
