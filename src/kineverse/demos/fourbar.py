"""A planar four-bar linkage: a kinematic loop closed by constraints (Table 4.1's ✗ for
URDF and the original system).

Ground pivots O = (0, 0) and C = (g, 0); the crank OA (length a, angle θ, driven), the
coupler AB (length b, angle φ relative to the crank) and the rocker CB (length c, angle
ψ). The loop closes where the coupler's end meets the rocker's end.
"""

from __future__ import annotations

import numpy as np

from .. import math as km
from ..motion import ConfigurationSolver, loop_closure

#: Link lengths [m]: crank, coupler, rocker, ground (a Grashof crank-rocker).
CRANK, COUPLER, ROCKER, GROUND = 1.0, 3.0, 2.5, 3.0


def symbols() -> tuple[km.Symbol, km.Symbol, km.Symbol]:
    return (
        km.Position("fourbar/crank"),
        km.Position("fourbar/coupler"),
        km.Position("fourbar/rocker"),
    )


def solver() -> ConfigurationSolver:
    """The closure solver: θ given, φ and ψ unknown."""
    theta, phi, psi = symbols()
    coupler_end = (
        km.rotation_z(theta)
        @ km.translation(CRANK, 0, 0)
        @ km.rotation_z(phi)
        @ km.translation(COUPLER, 0, 0)
    )
    rocker_end = km.translation(GROUND, 0, 0) @ km.rotation_z(psi) @ km.translation(ROCKER, 0, 0)
    return ConfigurationSolver(
        loop_closure(coupler_end, rocker_end, coordinates=(0, 1)), [phi, psi]
    )


def coupler_angle(theta: float) -> float:
    """Closed form of the coupler's absolute angle θ + φ (the open branch)."""
    a = CRANK * np.array([np.cos(theta), np.sin(theta)])
    to_c = np.array([GROUND, 0.0]) - a
    d = np.linalg.norm(to_c)
    beta = np.arccos((COUPLER**2 + d**2 - ROCKER**2) / (2 * COUPLER * d))
    return float(np.arctan2(to_c[1], to_c[0]) + beta)


def sweep(steps: int = 360) -> np.ndarray:
    """(θ, φ, ψ, residual) over a full crank revolution, each solved from the last."""
    theta, phi, psi = symbols()
    s = solver()
    alpha0 = coupler_angle(0.0)
    b0 = CRANK * np.array([1.0, 0.0]) + COUPLER * np.array([np.cos(alpha0), np.sin(alpha0)])
    state = {theta: 0.0, phi: alpha0, psi: float(np.arctan2(b0[1], b0[0] - GROUND))}
    rows = []
    for t in np.linspace(0.0, 2 * np.pi, steps + 1):
        state = s.solve({**state, theta: float(t)})
        rows.append((t, state[phi], state[psi], float(np.max(np.abs(s.residual(state))))))
    return np.array(rows)
