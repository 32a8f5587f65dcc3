"""What ``kineverse estimate`` reads: JSON lines observation files, or MCAP recordings
whose ``/tf`` frames are the parts."""

from __future__ import annotations

import argparse
import re
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..errors import EstimationError

_MCAP_MAGIC = b"\x89MCAP"


def _recording(path: FilePath, frames: list[str] | None) -> Any:
    """Observations from an MCAP recording: each frame's pose in the TF tree's root at
    every ``/tf`` message (static transforms composed in)."""
    from .._extras import require

    require("kineverse estimate on MCAP files", "record", "mcap", "rosbags")
    from ..estimation import Observations
    from ..interop.mcap import read_recording

    rec = read_recording(path)
    if not rec.tf_times:
        raise EstimationError(f"{path}: the recording has no /tf messages (nothing moves)")
    moving = {f for tf in rec.tf for child, (parent, _) in tf.items() for f in (child, parent)}
    first = rec.world_poses(rec.tf_times[0])
    if frames:
        unknown = [f for f in frames if f not in first]
        if unknown:
            known = ", ".join(sorted(first)[:20])
            raise EstimationError(f"{path}: no frames {', '.join(unknown)}; frames: {known}")
    chosen = frames or sorted(moving & set(first))
    stacks: dict[str, list[np.ndarray]] = {f: [] for f in chosen}
    stamps = []
    for stamp in rec.tf_times:
        world = rec.world_poses(stamp)
        if all(f in world for f in chosen):  # else: a frame not in the tree yet
            stamps.append(stamp)
            for f in chosen:
                stacks[f].append(world[f])
    if not stamps:
        raise EstimationError(f"{path}: no /tf message has every frame of {', '.join(chosen)}")
    times = np.asarray(stamps, dtype=float) * 1e-9
    names = {f: re.sub(r"[^A-Za-z0-9_]", "_", f) for f in chosen}  # model path parts
    if len(set(names.values())) < len(names):
        names = {f: f"f{k}_{n}" for k, (f, n) in enumerate(names.items())}
    poses = {names[f]: np.stack(s) for f, s in stacks.items()}
    return Observations(poses, times, None, len(rec.tf_times) - len(stamps))


def observations(args: argparse.Namespace) -> Any:
    """The observations of ``args.file`` (restricted to ``args.frames`` if given)."""
    from ..estimation import read_observations

    path = FilePath(args.file)
    try:
        with open(path, "rb") as f:
            magic = f.read(len(_MCAP_MAGIC))
    except OSError as exc:
        raise EstimationError(f"cannot read the observations {path}: {exc}") from None
    frames = [f for item in args.frames or [] for f in item.split(",") if f]
    if magic == _MCAP_MAGIC:
        return _recording(path, frames or None)
    obs = read_observations(path)
    if frames:
        unknown = [f for f in frames if f not in obs.poses]
        if unknown:
            raise EstimationError(
                f"{path}: no parts {', '.join(unknown)}; parts: {', '.join(obs.poses)}"
            )
        obs = type(obs)({f: obs.poses[f] for f in frames}, obs.times, obs.noise, obs.dropped)
    return obs
