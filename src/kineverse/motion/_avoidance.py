"""Collision-avoidance rows for the QP, from the collision scene's closest points.

For the candidate pairs within a query distance of some robot bodies, each row keeps a
pair's distance above ``d_min`` over the next step:

    d + ḋ·Δt/ξ ≥ d_min,   ḋ = nᵀ (J_a(q) l_a − J_b(q) l_b) u

(ξ = 1: the plain first-order row d + ḋ·Δt ≥ d_min; the default ξ = 0.5 lets a pair
close at most half its remaining gap per step, a velocity damper that absorbs the
first-order error of sliding witness points and rotating links)
with n the unit normal from b to a, l_a / l_b the witness points in their bodies' frames
and J(q) l the augmented Jacobian of a point fixed on a body (so differential drives and
any augmented entries take part); a side that no controlled velocity moves contributes
nothing. The QP sees ``g·u ≥ lower`` with ``g`` and ``lower`` as per-cycle parameters:
a fixed number of rows (the nearest pairs, unused rows inactive), so the problem's shape
never changes and DAQP warm-starts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..model import Constraint, Path, PathLike
from ._avoidance_rows import RowCandidates
from ._qp import _BIG, SoftConstraint

__all__ = ["CollisionAvoidance"]


class CollisionAvoidance:
    """Collision-avoidance rows for :class:`QPController`.

    Args:
        scene: the collision scene (``kineverse.geometry.CollisionScene``).
        controlled: the velocities the QP commands (their order is the rows' columns).
        bodies: the bodies to keep away from everything else (paths, or path prefixes
            such as ``"pr2/links"``).
        d_min: the smallest allowed distance [m].
        query_distance: pairs farther apart than this get no row [m].
        max_rows: the fixed number of rows (the nearest pairs fill them).
        weight: ``None`` for hard rows, else soft rows with this slack weight.
        gain: ξ ∈ (0, 1], the share of the gap to ``d_min`` a pair may close per step.
        max_speed: the largest separation speed a row demands when a pair is already
            closer than ``d_min`` [m/s] (keeps hard rows feasible).
        ignore: bodies whose pairs get no row (e.g. the object a robot pushes);
            :attr:`ignore` can change between cycles.
        ignore_rules: also rows for pairs the collision rules skip.
        against: only pairs whose other body is below one of these prefixes (e.g.
            ``"kitchen"``); default: any other body, the robot's own included.
        name: the prefix of the rows' and parameters' names.

    Use: pass :attr:`constraints` (hard) or :attr:`soft` and :attr:`parameters` to the
    QP; each cycle, after ``scene.update(state)``, pass
    ``parameter_values(state, dt)`` as (part of) its ``parameters``.
    """

    def __init__(
        self,
        scene: Any,
        controlled: Sequence[km.Symbol],
        bodies: Iterable[PathLike] | PathLike,
        *,
        d_min: float = 0.02,
        query_distance: float = 0.1,
        max_rows: int = 16,
        weight: float | None = None,
        gain: float = 0.5,
        max_speed: float = 0.1,
        ignore: Iterable[PathLike] = (),
        ignore_rules: bool = False,
        against: Iterable[PathLike] | PathLike | None = None,
        name: str = "avoidance",
    ) -> None:
        if not 0 <= d_min < query_distance:
            raise KineverseError(
                f"collision avoidance needs 0 ≤ d_min < query_distance, got {d_min}, "
                f"{query_distance}"
            )
        if not 0 < gain <= 1:
            raise KineverseError(f"collision avoidance needs 0 < gain ≤ 1, got {gain}")
        if max_rows < 1:
            raise KineverseError(f"collision avoidance needs max_rows ≥ 1, got {max_rows}")
        self.scene = scene
        self.controlled = tuple(controlled)
        self.d_min, self.query_distance = float(d_min), float(query_distance)
        self.max_rows, self.max_speed = int(max_rows), float(max_speed)
        self.gain = float(gain)
        self.ignore = {Path(b) for b in ignore}
        self.ignore_rules = ignore_rules
        wanted = _prefixes(bodies)
        self.bodies = {b for b in scene.bodies if any(w.is_prefix_of(b) for w in wanted)}
        others = _prefixes(against) if against is not None else [Path("")]
        self.others = {b for b in scene.bodies if any(w.is_prefix_of(b) for w in others)}
        # the scene's broad phase can leave out pairs between two other subtrees
        self._between = (_common(self.bodies), _common(self.others)) if against else None
        if not self.bodies:
            raise KineverseError(f"no body of the collision scene below {wanted}")
        positions = {s.integral() for s in self.controlled}
        self._movers = [
            b
            for b in scene.bodies
            if km.is_symbolic(scene.pose_expression(b))
            and km.free_symbols(scene.pose_expression(b)) & positions
        ]
        self._mover_index = {b: i for i, b in enumerate(self._movers)}
        jacobians = [km.jacobian(scene.pose_expression(b), self.controlled) for b in self._movers]
        used: set[km.Symbol] = set()
        for j in jacobians:
            used |= km.free_symbols(j)
        self.state_symbols = tuple(sorted(used, key=lambda s: s.name))
        # one C function, one output array (the compiled function's fastest call)
        self._jacobians = (
            km.compile(jacobians, self.state_symbols, backend="c") if jacobians else None
        )
        n_u, k = len(self.controlled), self.max_rows
        base = f"kineverse/{name}"
        self._g = [[km.Position(f"{base}/{r}/g{j}") for j in range(n_u)] for r in range(k)]
        self._lower = [km.Position(f"{base}/{r}/lower") for r in range(k)]
        #: The parameter symbols, in the order of :meth:`parameter_values`.
        self.parameters = tuple(s for r in range(k) for s in (*self._g[r], self._lower[r]))
        rows = []
        for r in range(k):
            expr = sum((g * u for g, u in zip(self._g[r], self.controlled, strict=True)), 0.0)
            rows.append((f"{name}/{r}", self._lower[r], km.as_expr(expr)))
        self.constraints: dict[str, Constraint] = {}
        self.soft: list[SoftConstraint] = []
        for row_name, lower, expr in rows:
            if weight is None:
                self.constraints[row_name] = Constraint(lower, _BIG, expr)
            else:
                self.soft.append(SoftConstraint(row_name, lower, _BIG, expr, weight))
        self._last: Any = None
        self._mask_paths: list[Path] | None = None
        self._mask_ignore: frozenset[Path] = frozenset()
        self._mask = np.zeros((0, 0), dtype=bool)
        self._mover_of = np.zeros(0, dtype=int)
        self._candidates = RowCandidates(scene, self.bodies, witnesses=self.WITNESSES)
        self._values = np.zeros(len(self.parameters))

    #: How many recent witness point pairs per body pair get a row.
    WITNESSES = 3

    def parameter_values(self, state: Mapping[km.Symbol, float], dt: float) -> np.ndarray:
        """The rows' parameters for the scene's current configuration (call
        ``scene.update(state)`` first) and the step ``dt`` [s]: per row the coefficients
        g (one per controlled velocity) and the lower bound ξ·(d_min − d)/Δt (capped at
        ``max_speed``); rows without a pair are inactive (g = 0, lower = −∞).

        Each pair gets a row for its witness points, and one for each other witness
        point pair it had in recent cycles (up to :attr:`WITNESSES` in all; "other":
        more than 1 mm apart on a body), carried with the bodies, at their separation
        along the carried normal: where the closest feature switches back and forth, as
        when a finger's face slides parallel to a drawer's bottom and the witness jumps
        between its corners, every corner stays constrained; and rows for the robot
        side's vertices near the plane through the other side's witness point (see
        :class:`~kineverse.motion._avoidance_rows.RowCandidates`). The nearest rows fill
        :attr:`max_rows`."""
        found = self.scene.pair_arrays(
            self.query_distance,
            between=self._between,
            ignore_rules=self.ignore_rules,
            bodies=self.bodies,
        )
        relevant = self._relevant_mask(found.paths)[found.first, found.second]
        pairs = found  # the relevant ones, nearest first
        if not relevant.all():
            pairs = found._replace(**{k: v[relevant] for k, v in _columns(found)})
        self._last = pairs
        n_u = len(self.controlled)
        values = self._values.reshape(self.max_rows, n_u + 1)
        values[:, :n_u] = 0.0
        values[:, n_u] = -_BIG
        if not len(pairs.first):
            self._candidates.forget()
            return self._values.copy()
        T = self.scene.body_poses(np.concatenate([pairs.first, pairs.second]))
        T_a, T_b = T[: len(pairs.first)], T[len(pairs.first) :]
        witness, distance = self._candidates(pairs, T_a, T_b)
        order = np.argsort(distance, kind="stable")[: self.max_rows]
        pair, la, lb, normal = witness[0][order], *(w[order] for w in witness[1:])
        distance = distance[order]
        k = len(order)
        g = np.zeros((k, n_u))
        if self._jacobians is not None:
            x = np.array([state.get(s, 0.0) for s in self.state_symbols])
            J = self._jacobians(x).reshape(len(self._movers), 4, 4, n_u)[:, :3]
            for bodies, local, sign in ((pairs.first, la, 1.0), (pairs.second, lb, -1.0)):
                index = self._mover_of[bodies[pair]]
                moving = index >= 0
                if not moving.any():
                    continue
                homogeneous = np.concatenate([local[moving], np.ones((moving.sum(), 1))], axis=1)
                # nᵀ (J l): the point's velocity along the normal
                g[moving] += sign * np.einsum(
                    "kr,krcu,kc->ku", normal[moving], J[index[moving]], homogeneous
                )
        lower = np.minimum(self.gain * (self.d_min - distance) / dt, self.max_speed)
        stuck = np.abs(g).max(axis=1) < 1e-12  # no controlled velocity moves the pair
        values[:k, :n_u] = g
        values[:k, n_u] = np.where(stuck, -_BIG, lower)
        return self._values.copy()

    @property
    def pairs(self) -> list[Any]:
        """The pairs of the last :meth:`parameter_values` call (nearest first, at most
        :attr:`max_rows`) as the scene's closest points (queried when read)."""
        last = self._last
        if last is None:
            return []
        paths = last.paths
        return [
            self.scene.closest_points(paths[a], paths[b])
            for a, b in zip(
                last.first[: self.max_rows].tolist(),
                last.second[: self.max_rows].tolist(),
                strict=True,
            )
        ]

    def _relevant_mask(self, paths: list[Path]) -> np.ndarray:
        """Which body pairs (by the scene's body indices) get rows: one body of
        :attr:`bodies` and one of :attr:`others`, neither ignored."""
        ignore = frozenset(self.ignore)
        if self._mask_paths is not paths or self._mask_ignore != ignore:
            mine = np.array([p in self.bodies for p in paths])
            others = np.array([p in self.others for p in paths])
            ok = ~np.array([p in self.ignore for p in paths])
            mask = (mine[:, None] & others[None, :]) | (others[:, None] & mine[None, :])
            self._mask = mask & ok[:, None] & ok[None, :]
            self._mover_of = np.array([self._mover_index.get(p, -1) for p in paths], dtype=int)
            self._mask_paths, self._mask_ignore = paths, ignore
        return self._mask


def _columns(found: Any) -> list[tuple[str, np.ndarray]]:
    return [(k, v) for k, v in found._asdict().items() if k != "paths"]


def _prefixes(paths: Iterable[PathLike] | PathLike) -> list[Path]:
    return [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]


def _common(paths: Iterable[Path]) -> Path:
    """The longest common prefix of some paths."""
    items = list(paths)
    out = items[0] if items else Path("")
    for p in items[1:]:
        n = 0
        while n < min(len(out), len(p)) and out[n] == p[n]:
            n += 1
        out = Path(out[:n])
    return out
