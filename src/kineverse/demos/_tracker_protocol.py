"""The protocol of the thesis' tracker evaluation (experiments.md §5): link groups, ground
truth, noise, one run over the noise levels, and the statistics."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import ForwardKinematics, PrismaticJoint
from ..model import Model, Path
from ..motion import ConfigurationTracker

__all__ = ["KITCHEN_GROUPS", "Level", "configurations", "noise", "run_configuration", "stats"]

_DRAWERS = ("left_lower", "left_upper", "middle_lower", "middle_upper", "right_lower")
#: the 26 cumulative link groups of the original script (experiments.md §5.2)
KITCHEN_GROUPS: tuple[tuple[str, ...], ...] = (
    ("room_link", "fridge_area", "fridge_area_footprint", "fridge_area_lower_drawer_handle",
     "fridge_area_lower_drawer_main"),
    ("iai_fridge_door", "iai_fridge_door_handle", "iai_fridge_main"),
    ("kitchen_island", "kitchen_island_footprint", "kitchen_island_left_panel",
     "kitchen_island_middle_panel", "kitchen_island_right_panel", "kitchen_island_stove"),
    *(
        (f"kitchen_island_{d}_drawer_main", f"kitchen_island_{d}_drawer_handle")
        for d in (*_DRAWERS, "right_upper")
    ),
    ("oven_area_area", "oven_area_area_footprint"),
    *(
        (f"oven_area_area_{d}_drawer_main", f"oven_area_area_{d}_drawer_handle")
        for d in ("left", "middle_lower", "middle_upper", "right")
    ),
    ("oven_area_oven_door", "oven_area_oven_door_handle"),
    ("oven_area_oven_knob_oven", "oven_area_oven_main", "oven_area_oven_panel",
     "oven_area_oven_knob_stove_1"),
    ("oven_area_oven_knob_stove_2",),
    ("oven_area_oven_knob_stove_3",),
    ("oven_area_oven_knob_stove_4",),
    ("sink_area", "sink_area_right_panel", "sink_area_sink"),
    ("sink_area_dish_washer_door", "sink_area_dish_washer_door_handle"),
    ("sink_area_dish_washer_main", "sink_area_footprint"),
    *(
        (f"sink_area_{d}_drawer_main", f"sink_area_{d}_drawer_handle")
        for d in ("left_bottom", "left_middle", "left_upper", "trash")
    ),
)  # fmt: skip


def _dofs(model: Model, frames: Sequence[Path]) -> frozenset[km.Symbol]:
    found: set[km.Symbol] = set()
    for f in frames:
        pose = model[f].pose
        if km.is_symbolic(pose):
            found |= km.free_symbols(pose)
    return frozenset(found)


def configurations(
    model: Model, root: Path, groups: Sequence[Sequence[str]] | None
) -> list[list[Path]]:
    """Cumulative frame lists; a group that adds no DoF adds no configuration (its links
    join the next one). ``groups=None``: one configuration of every link."""
    if groups is None:
        return [[root / "links" / name for name in model[root].links]]
    out: list[list[Path]] = []
    frames: list[Path] = []
    dof = 0
    for group in groups:
        frames = frames + [root / "links" / name for name in group]
        n = len(_dofs(model, frames))
        if n > dof:
            out.append(frames)
            dof = n
    return out


def _unit(rng: np.random.Generator, n: int, quarter: bool) -> np.ndarray:
    if quarter:  # the original's np_sphere_sampling: θ ∈ [0, π), z ∈ [0, 1)
        theta, z = rng.uniform(0, np.pi, n), rng.uniform(0, 1, n)
        s = np.sqrt(1 - z * z)
        return np.stack([s * np.cos(theta), s * np.sin(theta), z], axis=1)
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def noise(
    rng: np.random.Generator, n: int, sigma_lin: float, sigma_ang: float, quarter: bool
) -> np.ndarray:
    """n noise transforms N = T(dir·ℓ)·R(axis, θ), ℓ ~ N(0, σ_lin), θ ~ N(0, σ_ang)."""
    t = _unit(rng, n, quarter) * rng.normal(0, sigma_lin, (n, 1))
    axis = _unit(rng, n, quarter)
    angle = rng.normal(0, sigma_ang, n)
    K = np.zeros((n, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K -= K.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], (1 - np.cos(angle))[:, None, None]
    N = np.tile(np.eye(4), (n, 1, 1))
    N[:, :3, :3] += s * K + c * (K @ K)
    N[:, :3, 3] = t
    return N


@dataclass
class Level:
    """The samples of one noise level."""

    sigma_lin: float
    sigma_ang: float
    errors: list[float] = field(default_factory=list)
    prismatic: list[float] = field(default_factory=list)
    revolute: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    iteration_s: list[float] = field(default_factory=list)
    update_s: list[float] = field(default_factory=list)


def run_configuration(
    model: Model,
    frames: list[Path],
    fk: ForwardKinematics,
    levels: Sequence[tuple[float, float]],
    *,
    samples: int,
    rng: np.random.Generator,
    starts: dict[str, dict[km.Symbol, float]],
    quarter: bool,
    progress: Callable[[int], Any],
    on_sample: Callable[[tuple, np.ndarray, np.ndarray], Any] | None = None,
    **tracker_options: Any,
) -> dict[str, tuple[list[Level], ConfigurationTracker]]:
    """One (DoF, poses) configuration over all noise levels, for each method of
    ``starts`` (method → the estimate to start from) on the same observations, sample by
    sample in turn. Samples warm-start from the previous estimate; DoF new to this
    configuration start from 0."""
    trackers = {}
    for method, start in starts.items():
        tracker = ConfigurationTracker(model, frames, method=method, **tracker_options)  # type: ignore[arg-type]
        tracker.reset({s: v for s, v in start.items() if s in set(tracker.symbols)})
        trackers[method] = tracker
    symbols = next(iter(trackers.values())).symbols
    bounds = np.array([_bounds(model, s) for s in symbols])
    prismatic = np.array([_is_prismatic(model, s) for s in symbols])
    # a revolute joint whose range spans a full turn is the same at q and q ± 2π
    span = np.array([np.subtract(*model.bounds(s)[::-1]) for s in symbols])
    periodic = ~prismatic & ~(span < 2 * np.pi - 1e-9)
    fk_index = [fk.symbols.index(s) for s in symbols]
    link_index = [fk.links.index(f[-1]) for f in frames]
    out: dict[str, list[Level]] = {m: [] for m in trackers}
    for sigma_lin, sigma_ang in levels:
        truth = rng.uniform(bounds[:, 0], bounds[:, 1], (samples, len(symbols)))
        args = np.zeros((samples, len(fk.symbols)))
        args[:, fk_index] = truth
        poses = fk.function.batch(args)[:, link_index]
        N = noise(rng, samples * len(frames), sigma_lin, sigma_ang, quarter)
        noisy = poses @ N.reshape(samples, len(frames), 4, 4)
        for m in trackers:
            out[m].append(Level(sigma_lin, sigma_ang))
        for k in range(samples):
            obs = dict(zip(frames, noisy[k], strict=True))
            for m, tracker in trackers.items():
                t0 = time.perf_counter()
                est = tracker.update(obs)
                dt = time.perf_counter() - t0
                d = tracker.vector - truth[k]
                d[periodic] = np.angle(np.exp(1j * d[periodic]))
                _record(out[m][-1], np.abs(d), prismatic, est, dt)
                if on_sample is not None and m == next(iter(trackers)):
                    on_sample(symbols, truth[k], np.array(tracker.vector))
            progress(1)
    return {m: (out[m], trackers[m]) for m in trackers}


def _record(level: Level, err: np.ndarray, prismatic: np.ndarray, est: Any, dt: float) -> None:
    level.errors.append(float(err.mean()))
    if prismatic.any():
        level.prismatic.append(float(err[prismatic].mean()))
    if (~prismatic).any():
        level.revolute.append(float(err[~prismatic].mean()))
    level.iterations.append(est.iterations)
    level.iteration_s.append(dt / est.iterations)
    level.update_s.append(dt)


def _bounds(model: Model, s: km.Symbol) -> tuple[float, float]:
    lo, hi = model.bounds(s)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return -np.pi, np.pi  # the original's fallback for unlimited joints
    return lo, hi


def _is_prismatic(model: Model, s: km.Symbol) -> bool:
    return model.has(s.dof) and isinstance(model.get(s.dof), PrismaticJoint)


def stats(levels: Sequence[Level], *, cumulative: bool) -> list[dict[str, float]]:
    """Per level, or over levels 0…k (how the original aggregated): error mean, population
    SD, min, max; mean iterations; mean iteration and update time."""
    rows = []
    for k, level in enumerate(levels):
        group = levels[: k + 1] if cumulative else [level]

        def pool(name: str, group: Sequence[Level] = group) -> np.ndarray:
            return np.array([v for lv in group for v in getattr(lv, name)], dtype=float)

        e = pool("errors")
        rows.append(
            {
                "sigma_lin": level.sigma_lin,
                "sigma_ang": level.sigma_ang,
                "mean_error": float(e.mean()),
                "sd_error": float(e.std()),
                "min_error": float(e.min()),
                "max_error": float(e.max()),
                "mean_iterations": float(pool("iterations").mean()),
                "iteration_ms": float(pool("iteration_s").mean() * 1e3),
                "update_ms": float(pool("update_s").mean() * 1e3),
                "prismatic_error": float(np.mean(pool("prismatic")))
                if pool("prismatic").size
                else float("nan"),
                "revolute_error": float(np.mean(pool("revolute")))
                if pool("revolute").size
                else float("nan"),
            }
        )
    return rows
