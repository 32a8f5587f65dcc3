"""The pushing contact model of the thesis (§4.2.3, eq. 4.26–4.30).

An actuated link of the robot touches an object whose DoF x the QP controls too. The
closest points — r on the link, p on the object — and the unit normal n from the object
towards r come from the collision scene every cycle and enter the QP as *parameters*
(r and p in their bodies' frames, n in the world), so the rows are expressions of the
state with the contact geometry given from outside:

* no-pull: ṗ·n ≤ 0 (the object's point only moves away from the robot; n held constant),
* impenetrability: in contact the normal gap d = n·(r − p) may not close, ḋ ≥ −d; out of
  contact it may close at most by itself within the step Δt, ḋ ≥ −d/Δt (the thesis left it
  free there, so a long step could tunnel into the object),
* inanimate object: |ẋ| ≤ c·BIG with c = lt(d, threshold): x moves only in contact,
* (``keep_contact``, not in the thesis) in contact the object may not outrun the robot:
  ḋ ≤ max((threshold/2 − d)/Δt, −d), so the gap stays below the threshold and the push does not
  break off and restart (the chatter of the thesis' runs),
* the navigation distance of eq. 4.30 (``cross``) or the code's ``linear``/``cubic`` variants.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..model import Constraint

__all__ = ["NAVIGATION", "ContactModel", "contact_model", "rate", "surface_shift"]

_BIG = 1e9
NAVIGATION = ("cross", "linear", "cubic")
Navigation = Literal["cross", "linear", "cubic"]


def rate(e: Any, controlled: Sequence[km.Symbol]) -> km.Expr:
    """ė as far as the controlled velocities move it: Σ_j ∇e[u_j]·u_j (augmented gradients,
    so wheel velocities take part; anything else — parameters — is held constant)."""
    jac = km.jacobian(e, list(controlled))
    total = km.as_expr(0.0)
    for j, u in enumerate(controlled):
        total = total + jac[0, j] * u
    return total


def _xyz(v: Any) -> list[Any]:
    e = km.as_expr(v)
    return [e[i] for i in range(3)]


@dataclass(frozen=True, eq=False)
class ContactModel:
    """The contact's expressions, constraints and parameter symbols.

    ``parameters`` are ordered r_local (3, in the robot link's frame), p_local (3, in the
    object body's frame), n (3, world), direction (sign(goal − x) when the push began), Δt; use
    :meth:`values` to turn a :class:`~kineverse.geometry.ClosestPoints` into them.
    """

    name: str
    dof: km.Symbol
    r: list[Any]  # world point on the robot link
    p: list[Any]  # world point on the object (moved back along n by ``offset``)
    n: list[Any]  # the normal, a parameter
    distance: Any  # d = n·(r − p)
    in_contact: Any  # c = lt(d, threshold)
    constraints: dict[str, Constraint]
    parameters: tuple[km.Symbol, ...]
    offset: float
    along: Any  # n·∂p/∂x: how fast the object's point moves along n per unit of the DoF
    _tangent: list[Any]
    _misalignment: Any

    def navigation(self, kind: Navigation = "cross", *, hold_in_contact: bool = False) -> Any:
        """The distance the robot point should close, eq. 4.30: ‖p + v·s − r‖ with
        v = (cg × n) × n the tangential closing direction reversed (cg = ∂p/∂x towards the
        goal) and s = ‖cg × n‖ (``cross``), d (``linear``) or 2^(−½((d − 0.2)/0.04)²)
        (``cubic``). ``hold_in_contact`` scales v by 1 − c: in contact the target is the
        contact point itself, so a flipping normal cannot swing it around the handle."""
        if kind == "cross":
            scale = self._misalignment
        elif kind == "linear":
            scale = self.distance
        elif kind == "cubic":
            scale = km.power(2.0, -0.5 * ((self.distance - 0.2) / 0.04) ** 2)
        else:
            raise KineverseError(f"unknown navigation {kind!r}; choose {', '.join(NAVIGATION)}")
        if hold_in_contact:
            scale = scale * (1 - self.in_contact)
        gap = [p + t * scale - r for p, t, r in zip(self.p, self._tangent, self.r, strict=True)]
        return km.sqrt(gap[0] ** 2 + gap[1] ** 2 + gap[2] ** 2 + 1e-12)

    def values(
        self,
        local_robot: Any,
        point_object: Any,
        normal: Any,
        T_world_object: Any,
        direction: float,
        dt: float,
    ) -> np.ndarray:
        """The parameter vector: the robot's witness point in its link frame, the object's
        (world) witness point brought into the frame of the object body this model was
        built on (``T_world_object``, numeric), the normal, the closing direction (±1:
        sign(goal − x) when the push began) and Δt."""
        T = np.asarray(T_world_object, dtype=float)
        local_p = (np.asarray(point_object, dtype=float) - T[:3, 3]) @ T[:3, :3]
        return np.concatenate(
            [
                np.asarray(local_robot, dtype=float)[:3],
                local_p,
                np.asarray(normal)[:3],
                [direction, dt],
            ]
        )


def contact_model(
    T_world_link: Any,
    T_world_object: Any,
    dof: km.Symbol,
    controlled: Sequence[km.Symbol],
    *,
    name: str = "contact",
    threshold: float = 0.01,
    offset: float = 0.0,
    keep_contact: bool = False,
    follow_rate: float | None = None,
) -> ContactModel:
    """The contact between a robot link (pose ``T_world_link``) and an object body (pose
    ``T_world_object``) moved by the position symbol ``dof``, whose velocity is among
    ``controlled``. ``threshold`` [m]: the gap below which the bodies count as touching;
    ``offset`` [m]: the thesis' shift of p back along n (0: coal's points are exact);
    ``keep_contact``: the push may not break off by itself (see the module doc); the
    gap may open to threshold/2 within one step Δt, or with ``follow_rate`` [1/s] at
    ḋ ≤ max(follow_rate·(threshold/2 − d), −d) — for a closed loop on measured states,
    where the real object moves only as fast as the robot pushes it, so a per-step
    allowance would be granted again every cycle and the robot would lag its own push."""
    if dof.order != 0:
        raise KineverseError(f"the object's DoF must be a position symbol, not {dof.name}")
    if dof.derivative() not in set(controlled):
        raise KineverseError(f"{dof.derivative().name} must be a controlled velocity")
    sym = [
        km.Position(f"{name}/{k}")
        for k in ("r_x", "r_y", "r_z", "p_x", "p_y", "p_z", "n_x", "n_y", "n_z", "direction", "dt")
    ]
    r_local, p_local, n, direction, dt = sym[0:3], sym[3:6], sym[6:9], sym[9], sym[10]
    r = _xyz(km.as_expr(T_world_link) @ km.point3(*r_local))
    p_surface = _xyz(km.as_expr(T_world_object) @ km.point3(*p_local))
    p = [pi - ni * offset for pi, ni in zip(p_surface, n, strict=True)]
    d = sum((ni * (ri - pi) for ni, ri, pi in zip(n, r, p, strict=True)), km.as_expr(0.0))
    c = km.lt(d, threshold)
    u = list(controlled)
    # the contact point's motion towards the goal, and its part tangential to the surface
    dp = km.jacobian(km.vstack(p_surface), [dof.derivative()])
    cg = [direction * dp[i, 0] for i in range(3)]
    t_n = _xyz(km.cross(km.vector3(*cg), km.vector3(*n)))
    t_a = _xyz(km.cross(km.vector3(*t_n), km.vector3(*n)))
    misalignment = km.sqrt(t_n[0] ** 2 + t_n[1] ** 2 + t_n[2] ** 2 + 1e-12)
    normal_p = sum((ni * pi for ni, pi in zip(n, p, strict=True)), km.as_expr(0.0))
    gain = 1 / dt if follow_rate is None else follow_rate
    constraints = {
        f"{name}/no_pull": Constraint(-_BIG, 0.0, rate(normal_p, u)),
        f"{name}/impenetrability": Constraint(
            -c * d - (1 - c) * d / dt,
            c * km.maximum((threshold / 2 - d) * gain, -d) + (1 - c) * _BIG
            if keep_contact
            else _BIG,
            rate(d, u),
        ),
        f"{name}/inanimate": Constraint(-c * _BIG, c * _BIG, dof.derivative()),
    }
    along = sum((ni * dp[i, 0] for i, ni in enumerate(n)), km.as_expr(0.0))
    return ContactModel(
        name, dof, r, p, n, d, c, constraints, tuple(sym), offset, along, t_a, misalignment
    )


def surface_shift(
    distance: float,
    along: float,
    direction: float,
    x: float,
    bounds: tuple[float, float] = (-np.inf, np.inf),
    limit: float = 0.05,
) -> float:
    """How far the object's DoF (at ``x``) must move towards ``direction`` for a link
    ``distance`` (< 0) inside it to be on its surface again: the gap changes by −``along``
    per unit of the DoF. 0 when the normal is across the motion (|along| < 0.5: a side of
    the object) or the shift would go the other way; at most ``limit``, within ``bounds``."""
    if distance >= 0 or abs(along) < 0.5:
        return 0.0
    shift = distance / along
    if shift * direction <= 0:
        return 0.0
    shift = float(np.clip(shift, -limit, limit))
    return float(np.clip(x + shift, *bounds)) - x
