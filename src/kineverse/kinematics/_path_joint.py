"""A joint that moves its child along a smooth path in SE(3): one DoF s, no axis.

The path is a cubic spline in (translation t, rotation vector w) ∈ R⁶ written in the
truncated-power form c(s) = a₀ + a₁s + a₂s² + a₃s³ + Σ_j d_j · max(s − b_j, 0)³ (C²
at the breaks b_j), so its expression needs no branches; T(s) = Trans(t(s)) · exp[w(s)].
The estimation layer writes learned generic paths as this joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .. import math as km
from ..errors import KineverseError
from ..model import DEFAULT_REGISTRY, Constraint
from ._joints import Joint, Limits

__all__ = ["PathJoint"]


@dataclass(frozen=True, eq=False)
class PathJoint(Joint):
    """Motion along a path: ``breaks`` (b_j), ``coefficients`` (4 + len(breaks) rows of
    six: a₀ … a₃ then d_j, each (tx, ty, tz, wx, wy, wz)) and ``limits`` on s;
    ``reverse`` moves along the inverse, T(s)⁻¹."""

    breaks: tuple[float, ...] = ()
    coefficients: tuple[tuple[float, ...], ...] = ()
    limits: Limits = field(default_factory=Limits)
    reverse: bool = False

    def __post_init__(self) -> None:
        rows = tuple(tuple(float(v) for v in row) for row in self.coefficients)
        breaks = tuple(float(b) for b in self.breaks)
        if len(rows) != 4 + len(breaks) or any(len(row) != 6 for row in rows):
            raise KineverseError(
                f"joint {self.name}: a path needs 4 + {len(breaks)} coefficient rows of six "
                f"numbers (one per break), got {[len(r) for r in rows]}"
            )
        object.__setattr__(self, "coefficients", rows)
        object.__setattr__(self, "breaks", breaks)
        super().__post_init__()

    def dofs(self) -> tuple[km.Symbol, ...]:
        return (self.symbol(),)

    def motion(self) -> Any:
        s = self.symbol()
        terms: list[Any] = [1.0, s, s * s, s * s * s]
        terms += [km.power(km.maximum(s - b, 0.0), 3) for b in self.breaks]
        c = [
            sum(t * row[i] for t, row in zip(terms, self.coefficients, strict=True))
            for i in range(6)
        ]
        pose = km.translation(c[0], c[1], c[2]) @ km.rotation_vector(c[3], c[4], c[5])
        return km.inverse(pose) if self.reverse else pose

    def limit_constraints(self) -> dict[str, Constraint]:
        lo, hi = self.limits.lower, self.limits.upper
        if lo is None and hi is None:
            return {}
        inf = float("inf")
        return {
            "position": Constraint(
                -inf if lo is None else lo, inf if hi is None else hi, self.symbol()
            )
        }


DEFAULT_REGISTRY.add_type(PathJoint)
