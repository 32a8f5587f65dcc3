"""Thesis §4.2.3 / Table 4.4: three robots close the kitchen's doors and drawers by pushing.

``kineverse demo pushing`` builds each robot (PR2 and Fetch on an omni base, Fetch on its
differential drive) at the world origin with tucked arms beside the IAI kitchen, opens
one of the 12 handles of experiments.md §6.2 to Q = 0.4 and runs the generic pushing
controller (Δt = 0.1, at most 500 iterations, the thesis' stopping rule). Per part it
writes the thesis' plots and a four-frame picture (Fig. 4.26); ``table_4_4.md`` puts the
thesis' iteration times beside ours.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..motion import PushingController
from ._pushing_world import PARTS, ROBOTS, World, build

#: Table 4.4 of the thesis: mean and σ of the iteration time [ms] and the DoF count
THESIS = {"fetch-diff": (14.3, 0.77, 18), "fetch-omni": (13.5, 0.28, 19), "pr2": (15.7, 0.71, 49)}

#: the thesis' formulation ("baseline") and ours: see docs/pushing.md
VARIANTS: dict[str, dict[str, Any]] = {
    "thesis": {
        "navigation": "cross",
        "keep_contact": False,
        "normal_smoothing": 0.0,
        "reach_integral_in_contact": True,
        "hold_navigation": False,
    },
    "kineverse": {"navigation": "cross"},  # the controller's defaults
}


@dataclass
class PartRun:
    """One push: its outcome and what was recorded per iteration."""

    part: str
    closed: bool
    iterations: int
    final_q: float
    seconds: np.ndarray
    geometry_seconds: np.ndarray
    reason: str
    states: list[dict[km.Symbol, float]] = field(default_factory=list)
    terms: list[dict[str, float]] = field(default_factory=list)
    contacts: list[Any] = field(default_factory=list)
    oscillations: int = 0

    def summary(self) -> dict[str, Any]:
        return {
            "closed": self.closed,
            "iterations": self.iterations,
            "final_q": round(self.final_q, 6),
            "iteration_ms": round(float(np.mean(self.seconds)) * 1e3, 4),
            "oscillations": self.oscillations,
        }


def controller(world: World, part: str, *, variant: str = "kineverse", **kwargs: Any) -> Any:
    """The pushing controller of ``part`` for the world's robot."""
    options = {**VARIANTS[variant], **kwargs}
    return PushingController(
        world.model,
        world.scene,
        robot=world.prefix,
        contact_link=world.contact_link,
        target=world.target(part),
        base=world.base,
        camera=world.camera,
        camera_axis=world.camera_axis,
        bodies=[f"kitchen/links/{part}"],
        **options,
    )


def oscillations(run: PartRun, link_pose: Any, dt: float, deadband: float = 1e-3) -> int:
    """Sign changes of the contact point's velocity along the normal over the steps that
    start in contact (ignoring |ṙ·n| < ``deadband`` m/s): the end effector's jitter of §4.2.3."""
    signs = []
    for k in range(len(run.contacts) - 1):
        cp, term = run.contacts[k], run.terms[k]
        if term["in_contact"] < 0.5:
            signs.append(0)
            continue
        T = link_pose(run.states[k + 1])
        moved = T[:3, :3] @ cp.local_a + T[:3, 3] - cp.point_a
        v = float(moved @ cp.normal) / dt
        signs.append(0 if abs(v) < deadband else int(np.sign(v)))
    nonzero = [s for s in signs if s]
    return int(sum(a != b for a, b in itertools.pairwise(nonzero)))


def push(
    world: World,
    part: str,
    *,
    opening: float = 0.4,
    dt: float = 0.1,
    iterations: int = 500,
    record: bool = True,
    variant: str = "kineverse",
    **kwargs: Any,
) -> PartRun:
    """Open ``part`` to ``opening``, push it closed, record every iteration."""
    c = controller(world, part, variant=variant, **kwargs)
    x = world.target(part)
    states: list[dict[km.Symbol, float]] = []
    terms: list[dict[str, float]] = []
    contacts: list[Any] = []

    def log(i: int, state: dict, command: dict) -> None:
        if record:
            states.append(state)
            terms.append(c.last_terms)
            contacts.append(c.last_contact)

    start = {**world.start, x: opening}
    if record:
        states.append(start)
    result = c.run(start, dt=dt, iterations=iterations, on_step=log)
    run = PartRun(
        part,
        result.closed,
        result.iterations,
        float(result.state.get(x, 0.0)),
        result.seconds,
        result.geometry_seconds,
        result.reason,
        states,
        terms,
        contacts,
    )
    if record:
        pose = km.compile(
            world.model.get(world.contact_link / "pose"), c.qp.state_symbols, backend="c"
        )
        args = c.qp.state_symbols
        run.oscillations = oscillations(
            run, lambda s: pose(np.array([s.get(a, 0.0) for a in args])), dt
        )
    return run


def table(results: dict[str, dict[str, PartRun]]) -> str:
    """Table 4.4 with our figures beside the thesis'."""
    lines = [
        "| robot | thesis ∅ iteration | thesis σ | ours ∅ iteration | ours σ | closed | "
        "∅ iterations | oscillations |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for robot, runs in results.items():
        per_part = np.array([np.mean(r.seconds) * 1e3 for r in runs.values()])
        mean, sd, _ = THESIS[robot]
        lines.append(
            f"| {robot} | {mean} ms | {sd} ms | {per_part.mean():.3f} ms | "
            f"{per_part.std():.3f} ms | {sum(r.closed for r in runs.values())}/{len(runs)} | "
            f"{np.mean([r.iterations for r in runs.values()]):.1f} | "
            f"{sum(r.oscillations for r in runs.values())} |"
        )
    return "\n".join(lines) + "\n"


def main(
    robot: str = "all",
    *,
    part: str | None = None,
    base_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    opening: float = 0.4,
    out: str | FilePath = "pushing",
    pictures: bool = True,
    variant: str = "kineverse",
    progress: bool = True,
    record: bool = False,
) -> dict[str, Any]:
    """Run the experiment; returns ``{robot: {part: summary}}`` plus the files written.
    ``record``: also an MCAP recording per push (``kineverse view --replay``)."""
    from ._pushing_plots import four_frames, plot_part

    robots = list(ROBOTS) if robot == "all" else [robot]
    if robot != "all" and robot not in ROBOTS:
        raise KineverseError(f"unknown robot {robot!r}; choose {', '.join(ROBOTS)} or all")
    parts = [part] if part else list(PARTS)
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        raise KineverseError(f"unknown part {unknown[0]!r}; choose one of {', '.join(PARTS)}")
    outdir = FilePath(out)
    outdir.mkdir(parents=True, exist_ok=True)
    bar = _progress(len(robots) * len(parts), progress)
    results: dict[str, dict[str, PartRun]] = {}
    files: list[str] = []
    for name in robots:
        world = build(name, base_pose=base_pose)
        results[name] = {}
        for p in parts:
            bar.set_description(f"{name} {p}")
            run = push(world, p, opening=opening, variant=variant)
            results[name][p] = run
            files.append(str(plot_part(world, run, outdir / f"{name}_{p}_plots.png")))
            if pictures:
                files.append(str(four_frames(world, run, outdir / f"{name}_{p}_frames.png")))
            if record:
                files.append(str(record_push(world, run, outdir / f"{name}_{p}.mcap")))
            bar.update(1)
    bar.close()
    (outdir / "table_4_4.md").write_text(table(results))
    summary = {n: {p: r.summary() for p, r in runs.items()} for n, runs in results.items()}
    (outdir / "pushing.json").write_text(json.dumps(summary, indent=1))
    return {"results": summary, "table": str(outdir / "table_4_4.md"), "files": files}


def record_push(world: World, run: PartRun, path: FilePath, dt: float = 0.1) -> FilePath:
    """A push as an MCAP recording: robot and kitchen, one sample per iteration."""
    from ..interop.mcap import write_recording

    write_recording(path, world.model, ((k * dt, s) for k, s in enumerate(run.states)))
    return path


def _progress(total: int, enabled: bool) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:  # the progress extra is optional

        class _Quiet:
            def set_description(self, _text: str) -> None: ...
            def update(self, _n: int) -> None: ...
            def close(self) -> None: ...

        return _Quiet()
    return tqdm(total=total, disable=not enabled, unit="part")
