"""What both tracker methods share: the tracked frames' pose expressions, the observation
parameters, the DoF and the model's position constraints on them."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .. import math as km
from ..errors import TrackerError
from ..model import Constraint, Path, PathLike

__all__ = ["TrackerProblem", "safe_norm"]

OBS = 12  # observation values per frame: R row-major (9), then p (3)


def safe_norm(entries: list[Any]) -> Any:
    """‖v‖ with the gradient 0 (not NaN) at v = 0."""
    s = entries[0] * entries[0]
    for e in entries[1:]:
        s = s + e * e
    positive = km.as_expr(s).sx > 0  # a selector only: no gradient flows through it
    return km.if_else(positive, km.sqrt(km.if_else(positive, s, 1.0)), 0.0)


def _pose_of(model: Any, path: Path) -> Any:
    try:
        value = model.get(path)
    except KeyError:
        raise TrackerError(f"the model has no frame {path}", frame=str(path)) from None
    pose = getattr(value, "pose", value)
    shape = getattr(pose, "shape", None)
    if shape != (4, 4):
        raise TrackerError(
            f"{path} is a {type(value).__name__}, not a frame (a rigid body, a frame or a 4×4 "
            "pose expression)",
            frame=str(path),
        )
    return pose


@dataclass
class TrackerProblem:
    """Tracked frames (those whose pose has free symbols), their poses T(q), one parameter
    block per frame (its observation and an active flag), the DoF and the constraints."""

    keys: tuple[Path, ...]  # tracked frames, in the given order
    static: tuple[Path, ...]  # frames whose pose does not depend on any DoF
    poses: list[Any]
    dofs: tuple[km.Symbol, ...]
    observed: Sequence[Sequence[km.Symbol]]  # per tracked frame: 12 observation symbols
    active: Sequence[km.Symbol]  # per tracked frame: 1 = observed in this update, 0 = not
    constraints: dict[Path, Constraint]

    @property
    def parameters(self) -> tuple[km.Symbol, ...]:
        return (*[s for block in self.observed for s in block], *self.active)

    @classmethod
    def build(cls, model: Any, frames: Iterable[PathLike], tag: str) -> TrackerProblem:
        keys: list[Path] = []
        static: list[Path] = []
        poses: list[Any] = []
        dofs: set[km.Symbol] = set()
        seen: set[Path] = set()
        for frame in frames:
            path = Path(frame)
            if path in seen:
                raise TrackerError(f"the frame {path} is listed twice", frame=str(path))
            seen.add(path)
            pose = _pose_of(model, path)
            symbols = km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()
            if not symbols:
                static.append(path)
                continue
            keys.append(path)
            poses.append(pose)
            dofs |= {s for s in symbols if s.order == 0}
        if not keys:
            raise TrackerError("none of the frames moves with a DoF: there is nothing to track")
        ordered = tuple(sorted(dofs, key=lambda s: s.name))
        dof_set = frozenset(ordered)
        constraints: dict[Path, Constraint] = {}
        for name, c in model.constraints_affecting(ordered).items():
            # position constraints among the tracked DoF; velocity limits are left out (one
            # observation has no dynamics), constraints on other symbols are not ours to hold
            if c.symbols and all(s.order == 0 for s in c.symbols) and c.symbols <= dof_set:
                constraints[name] = c
        observed = [
            [km.Position(f"{tag}/frame_{i}/observed_{k}") for k in range(OBS)]
            for i in range(len(keys))
        ]
        active = [km.Position(f"{tag}/frame_{i}/active") for i in range(len(keys))]
        return cls(tuple(keys), tuple(static), poses, ordered, observed, active, constraints)

    def residual_parts(self, i: int) -> tuple[list[Any], list[Any]]:
        """Frame i's position (3) and rotation (9, row-major) differences T(q) − T̃,
        times its active flag."""
        T, obs, on = self.poses[i], self.observed[i], self.active[i]
        rot = [on * (T[r, c] - obs[3 * r + c]) for r in range(3) for c in range(3)]
        pos = [on * (T[r, 3] - obs[9 + r]) for r in range(3)]
        return pos, rot

    def simple_bounds(self) -> tuple[np.ndarray, np.ndarray, dict[Path, Constraint]]:
        """Constant bounds on a DoF itself as (lower, upper) arrays; the other constraints."""
        lower = np.full(len(self.dofs), -np.inf)
        upper = np.full(len(self.dofs), np.inf)
        index = {s: j for j, s in enumerate(self.dofs)}
        rest: dict[Path, Constraint] = {}
        for name, c in self.constraints.items():
            e, lo_e, hi_e = (km.as_expr(x) for x in (c.expr, c.lower, c.upper))
            if isinstance(e, km.Symbol) and e in index and lo_e.is_constant and hi_e.is_constant:
                lo, hi = (float(ca.DM(x.value_sx)) for x in (lo_e, hi_e))
                j = index[e]
                lower[j], upper[j] = max(lower[j], lo), min(upper[j], hi)
            else:
                rest[name] = c
        return lower, upper, rest
