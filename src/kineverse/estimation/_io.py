"""Observation files: poses of parts over time as JSON lines.

One JSON object per line, one observed pose of one part at one time::

    {"part": "door", "t": 0.25, "xyz": [0.7, 0.1, 0.4], "quat": [0, 0, 0.38, 0.92]}
    {"part": "door", "t": 0.50, "pose": [[1, 0, 0, 0.7], [0, 1, 0, 0.1], [0, 0, 1, 0.4],
                                          [0, 0, 0, 1]]}
    {"part": "drawer", "t": 0.50, "xyz": [...], "quat": [...], "sigma": [0.005, 0.035]}

``part`` (a name), ``t`` (seconds), and the pose in one common frame: ``pose`` (a 4×4
homogeneous transform, row by row) or ``xyz`` [m] with ``quat`` (x, y, z, w; the ROS
order, unit norm). ``sigma`` (optional): the observation's noise, position [m] and rotation
[rad] standard deviations. Blank lines are skipped. A time step is used where every part
was observed; the others are dropped (and counted).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..errors import EstimationError
from ._families import Noise
from ._observations import as_poses

__all__ = ["Observations", "read_observations", "write_observations"]

_MAX_LINE = 1 << 20


@dataclass(frozen=True, eq=False)
class Observations:
    """Poses of parts at common times: ``poses`` (part → (n, 4, 4)), ``times`` ((n,) s),
    ``noise`` (the median of the observations' ``sigma`` where given, else None) and
    ``dropped`` (time steps left out because some part was not observed then)."""

    poses: dict[str, np.ndarray]
    times: np.ndarray
    noise: Noise | None = None
    dropped: int = 0


def _fail(path: FilePath, line: int, message: str, part: str | None = None) -> EstimationError:
    return EstimationError(f"{path}:{line}: {message}", part=part)


def _pose(row: Mapping[str, Any], path: FilePath, line: int, part: str) -> np.ndarray:
    try:
        if "pose" in row:
            return as_poses([row["pose"]], part)[0]
        if "xyz" in row and "quat" in row:
            xyz, quat = list(row["xyz"]), list(row["quat"])
            if len(xyz) != 3 or len(quat) != 4:
                raise _fail(path, line, "xyz needs 3 numbers and quat 4 (x, y, z, w)", part)
            return as_poses([[*xyz, *quat]], part)[0]
    except EstimationError as exc:
        raise _fail(path, line, str(exc), part) from None
    except TypeError:
        raise _fail(path, line, "xyz and quat must be lists of numbers", part) from None
    raise _fail(path, line, 'a pose needs "pose" (4×4) or "xyz" and "quat" (x, y, z, w)', part)


def _sigma(row: Mapping[str, Any], path: FilePath, line: int) -> tuple[float, float] | None:
    if "sigma" not in row:
        return None
    s = row["sigma"]
    if not (isinstance(s, list) and len(s) == 2 and all(isinstance(v, int | float) for v in s)):
        raise _fail(path, line, "sigma must be [position m, rotation rad]")
    if not all(math.isfinite(v) and v > 0 for v in s):
        raise _fail(path, line, "sigma must be two finite positive numbers")
    return float(s[0]), float(s[1])


def _row(text: str, path: FilePath, line: int) -> tuple[str, float, np.ndarray, Any]:
    if len(text) > _MAX_LINE:
        raise _fail(path, line, f"the line is longer than {_MAX_LINE} characters")
    try:
        row = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _fail(path, line, f"not JSON ({exc.msg}); one object per line expected") from None
    if not isinstance(row, dict):
        raise _fail(path, line, 'each line must be a JSON object {"part": ..., "t": ..., ...}')
    part, t = row.get("part"), row.get("t")
    if not isinstance(part, str) or not part:
        raise _fail(path, line, '"part" must be a non-empty string')
    if not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t):
        raise _fail(path, line, '"t" must be a finite number of seconds', part)
    return part, float(t), _pose(row, path, line, part), _sigma(row, path, line)


def read_observations(path: str | FilePath) -> Observations:
    """Read a JSON lines observation file (the format above).

    Raises:
        EstimationError: the file cannot be read, a line is malformed (the message names
            the line), a part is observed twice at one time, or no time step has every
            part.
    """
    path = FilePath(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise EstimationError(f"cannot read the observations {path}: {exc}") from None
    by_time: dict[float, dict[str, np.ndarray]] = {}
    sigmas: list[tuple[float, float]] = []
    parts: dict[str, None] = {}
    for line, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        part, t, pose, sigma = _row(raw, path, line)
        step = by_time.setdefault(t, {})
        if part in step:
            raise _fail(path, line, f"part {part!r} is observed twice at t = {t}", part)
        step[part] = pose
        parts.setdefault(part)
        if sigma is not None:
            sigmas.append(sigma)
    if not parts:
        raise EstimationError(f"{path}: no observations (one JSON object per line expected)")
    complete = sorted(t for t, step in by_time.items() if len(step) == len(parts))
    if not complete:
        raise EstimationError(f"{path}: no time step has every part ({', '.join(parts)}) observed")
    poses = {p: np.stack([by_time[t][p] for t in complete]) for p in parts}
    noise = None
    if sigmas:
        s = np.median(np.asarray(sigmas), axis=0)
        noise = Noise(position=float(s[0]), rotation=float(s[1]))
    return Observations(poses, np.asarray(complete), noise, len(by_time) - len(complete))


def write_observations(
    path: str | FilePath,
    poses: Mapping[str, Any],
    times: Any,
    *,
    sigma: tuple[float, float] | None = None,
) -> int:
    """Write ``poses`` (part → (n, 4, 4)) at ``times`` ((n,) s) as JSON lines (4×4
    ``pose`` rows, ``sigma`` = (position m, rotation rad) on each line if given); returns
    the number of lines."""
    t = np.asarray(times, dtype=float).reshape(-1)
    stacks = {name: as_poses(value, name) for name, value in poses.items()}
    lines = []
    for k, stamp in enumerate(t.tolist()):
        for name, stack in stacks.items():
            row: dict[str, Any] = {"part": name, "t": stamp, "pose": stack[k].tolist()}
            if sigma is not None:
                row["sigma"] = [float(sigma[0]), float(sigma[1])]
            lines.append(json.dumps(row))
    try:
        FilePath(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise EstimationError(f"cannot write the observations {path}: {exc}") from None
    return len(lines)
