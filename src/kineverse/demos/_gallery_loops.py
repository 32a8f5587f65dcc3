"""The gallery's closed chains: the four-bar loop and the two-actuator pitch/roll platform
(thesis eq. 4.2–4.4)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import RigidBody
from ..model import Create, Model, Path, SetConstraint
from . import fourbar
from ._gallery_draw import numeric


def four_bar() -> tuple[Model, dict, Callable[[], bool]]:
    theta, phi, psi = fourbar.symbols()
    m = Model()
    m.append("create", Create("fourbar", {"links": {}}))
    crank = km.rotation_z(theta) @ km.translation(fourbar.CRANK, 0, 0)
    coupler = crank @ km.rotation_z(phi) @ km.translation(fourbar.COUPLER, 0, 0)
    rocker = km.translation(fourbar.GROUND, 0, 0) @ km.rotation_z(psi)
    links = (
        ("ground", None, np.eye(4)),
        ("crank", "ground", crank),
        ("coupler", "crank", coupler),
        ("rocker_pivot", "ground", km.translation(fourbar.GROUND, 0, 0)),
        ("rocker", "rocker_pivot", rocker @ km.translation(fourbar.ROCKER, 0, 0)),
    )
    for name, parent, pose in links:
        m.append(
            f"link {name}",
            Create(
                f"fourbar/links/{name}",
                RigidBody(
                    parent=None if parent is None else Path(f"fourbar/links/{parent}"), pose=pose
                ),
            ),
        )
    rows = fourbar.sweep(72)
    state = {theta: rows[9, 0], phi: rows[9, 1], psi: rows[9, 2]}
    return m, state, lambda: float(np.max(rows[:, 3])) <= 1e-9


#: the pitch/roll platform: mount offset, bridge length [m], null angle [rad], actuator range
MOUNT, BRIDGE, NULL_ANGLE, ACTUATOR = 0.1, 0.14, np.pi / 5, (0.10, 0.15)


def platform() -> tuple[Model, dict, Callable[[], bool]]:
    """Two linear actuators tilt a platform about its anchor (pitch and roll).

    Each actuator (length l, between its base at the mount offset and the end of a
    bridge of fixed length pivoting at the anchor) sets its bridge angle by the law of
    cosines, α = acos((m² + b² − l²)/(2mb)); the tilt is α − α(l_min) + null angle
    offset. (A reconstruction from the parameters of thesis eq. 4.2–4.4.)
    """
    l1, l2 = km.Position("platform/actuator_1"), km.Position("platform/actuator_2")

    def alpha(length: Any) -> Any:
        return km.acos((MOUNT**2 + BRIDGE**2 - length * length) / (2 * MOUNT * BRIDGE))

    pitch = alpha(l1) - alpha(ACTUATOR[0]) - NULL_ANGLE / 4
    roll = alpha(l2) - alpha(ACTUATOR[0]) - NULL_ANGLE / 4
    m = Model()
    m.append("create", Create("platform", {"links": {}, "limits": {}}))
    m.append("anchor", Create("platform/links/anchor", RigidBody()))
    ends = {}
    for i, (length, angle_axis) in enumerate(((l1, 1), (l2, 0)), start=1):
        a = alpha(length)
        base = km.translation(MOUNT, 0, 0) if angle_axis == 1 else km.translation(0, MOUNT, 0)
        end = (
            km.translation(BRIDGE * km.cos(a), 0, BRIDGE * km.sin(a))
            if angle_axis == 1
            else km.translation(0, BRIDGE * km.cos(a), BRIDGE * km.sin(a))
        )
        m.append(
            f"base {i}",
            Create(
                f"platform/links/base_{i}",
                RigidBody(parent=Path("platform/links/anchor"), pose=base),
            ),
        )
        m.append(
            f"end {i}",
            Create(
                f"platform/links/end_{i}",
                RigidBody(parent=Path(f"platform/links/base_{i}"), pose=end),
            ),
        )
        m.append(f"range {i}", SetConstraint(f"platform/limits/actuator_{i}", *ACTUATOR, length))
        ends[i] = (length, base, end)
    top = km.rotation_y(-pitch) @ km.rotation_x(roll) @ km.translation(0, 0, 0.05)
    m.append(
        "top",
        Create("platform/links/top", RigidBody(parent=Path("platform/links/anchor"), pose=top)),
    )

    def check() -> bool:  # the bridge ends stay at the bridge length from the anchor and
        for v1 in np.linspace(*ACTUATOR, 6):  # each actuator spans its base and bridge end
            for v2 in np.linspace(*ACTUATOR, 6):
                state = {l1: v1, l2: v2}
                for length, base, end in ends.values():
                    e = numeric(end, state)[:3, 3]
                    b = numeric(base, state)[:3, 3]
                    if abs(np.linalg.norm(e) - BRIDGE) > 1e-12:
                        return False
                    if abs(np.linalg.norm(e - b) - state[length]) > 1e-12:
                        return False
        return True

    return m, {l1: 0.12, l2: 0.14}, check
