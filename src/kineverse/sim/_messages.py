"""The simulator's messages (protocol version 1, see docs/protocol.md, "Simulation"):
joint states with velocities and a stamp, pose observations, velocity commands."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import KineverseError
from ..network import PROTOCOL_VERSION, Keys, matrices_from_poses, poses_from_matrices
from ..network._protocol import field, parse, strings

__all__ = [
    "SimKeys",
    "command_message",
    "observation_message",
    "read_command",
    "read_observation",
    "read_state",
    "state_message",
]


class SimKeys(Keys):
    """The network keys plus the simulation's: ``…/commands/<robot>`` (velocity
    commands), ``…/observations`` (pose observations), ``…/sim/truth`` (ground truth of
    the passive objects' DoF) and ``…/sim/status``."""

    def __init__(self, world: str) -> None:
        super().__init__(world)
        self.observations = f"{self.root}/observations"
        self.truth = f"{self.root}/sim/truth"
        self.status = f"{self.root}/sim/status"

    def commands(self, robot: str) -> str:
        if not robot or any(c in robot for c in "*$?# "):
            raise KineverseError(f"invalid robot name {robot!r}")
        return f"{self.root}/commands/{robot}"


def _numbers(doc: Mapping[str, Any], name: str, n: int) -> list[float] | None:
    values = field(doc, name, list, None)
    if values is None:
        return None
    if len(values) != n or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise KineverseError(f"{name!r} must be numbers, one per name")
    return [float(v) for v in values]


def state_message(
    positions: Mapping[str, float],
    *,
    stamp: float,
    velocities: Mapping[str, float] | None = None,
    **extra: Any,
) -> str:
    """The frame publisher's joint-state format ``{"v", "name", "position"}`` plus
    ``"stamp"`` (sim time [s]), optional ``"velocity"`` and extra fields (e.g. the
    tracker's per-DoF ``"sigma"``)."""
    doc: dict[str, Any] = {
        "v": PROTOCOL_VERSION,
        "stamp": float(stamp),
        "name": list(positions),
        "position": [float(v) for v in positions.values()],
    }
    if velocities is not None:
        doc["velocity"] = [float(velocities[n]) for n in positions]
    doc.update(extra)
    return json.dumps(doc)


def read_state(payload: bytes | str) -> tuple[dict[str, float], dict[str, Any]]:
    """{name: position} and the whole document of a joint-state message."""
    doc = parse(payload)
    names = strings(doc, "name") or []
    positions = _numbers(doc, "position", len(names)) or []
    if len(positions) != len(names):
        raise KineverseError("'position' must be numbers, one per name")
    return dict(zip(names, positions, strict=True)), doc


def command_message(velocities: Mapping[str, float], *, stamp: float, **extra: Any) -> str:
    """A velocity command ``{"v", "stamp", "name", "velocity"}`` (DoF names: joint paths,
    base inputs ``<base>/x|y|theta`` or ``<base>/wheel_left|wheel_right``)."""
    doc = {
        "v": PROTOCOL_VERSION,
        "stamp": float(stamp),
        "name": list(velocities),
        "velocity": [float(v) for v in velocities.values()],
        **extra,
    }
    return json.dumps(doc)


def read_command(payload: bytes | str) -> dict[str, float]:
    doc = parse(payload)
    names = strings(doc, "name") or []
    values = _numbers(doc, "velocity", len(names)) or []
    if len(values) != len(names) or not all(np.isfinite(values)):
        raise KineverseError("'velocity' must be finite numbers, one per name")
    return dict(zip(names, values, strict=True))


def observation_message(
    poses: Mapping[str, np.ndarray], sigma: Mapping[str, float], *, stamp: float, camera: str
) -> str:
    """Observed poses ``{"v", "stamp", "camera", "frames": {path: [x y z qx qy qz qw]},
    "sigma": {path: σ}}`` (σ: the noise's standard deviation, m and rad)."""
    names = list(poses)
    rows = poses_from_matrices(np.stack([poses[n] for n in names])) if names else np.zeros((0, 7))
    return json.dumps(
        {
            "v": PROTOCOL_VERSION,
            "stamp": float(stamp),
            "camera": camera,
            "frames": {n: [float(x) for x in r] for n, r in zip(names, rows, strict=True)},
            "sigma": {n: float(sigma[n]) for n in names},
        }
    )


def read_observation(payload: bytes | str) -> tuple[float, dict[str, np.ndarray], dict[str, float]]:
    """Stamp, {frame path: 4×4 T_world_frame} and {frame path: σ} of an observation."""
    doc = parse(payload)
    frames = field(doc, "frames", dict, {})
    sigma = field(doc, "sigma", dict, {})
    names = list(frames)
    try:
        T = matrices_from_poses(np.array([frames[n] for n in names], dtype=float))
    except (ValueError, TypeError):
        raise KineverseError("'frames' must map paths to 7 numbers each") from None
    if not np.isfinite(T).all():
        raise KineverseError("observation poses must be finite")
    stamp = float(field(doc, "stamp", (int, float), 0.0))
    return (
        stamp,
        dict(zip(names, T, strict=True)),
        {n: float(sigma.get(n, 0.0)) for n in names},
    )
