"""Articulation estimation on ground truth (issue 18): the kitchen's 23 joints, the
gallery's mechanisms and two example-robot-data arms, each joint opened and closed once,
observed with the tracker's noise model at several levels (plus outliers at the middle
one); Kineverse's families beside a Sturm-style baseline (fixed, prismatic, revolute only)
on the same observations with the same fitting.

The kitchen is evaluated per articulated sub-tree (each body that joints hang from, with
the parts they move: 8 sub-trees, 60 pairs instead of the whole kitchen's 276), its joints
moving in turn; every pair is fitted as in one scene of the whole kitchen, only fewer
pairs are (the full kitchen's 276 pairs take too long before faster fitting lands).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path as FilePath
from typing import Any

from ._estimation_eval import BASELINE, FULL, Level, run_scene
from ._estimation_mechanisms import mechanisms
from ._estimation_report import aggregate, plot, write_table
from ._estimation_scenes import arm, kitchen_subtrees, kitchen_whole

__all__ = [
    "DEFAULT_LEVELS", "GROUPS", "METHODS", "evaluate", "levels_with_outliers", "main", "scenes"
]  # fmt: skip

#: (mm, deg) of the tracker issue's noise levels
DEFAULT_LEVELS = ((0.0, 0.0), (5.0, 2.0), (10.0, 5.0), (20.0, 10.0))
GROUPS = ("kitchen", "mechanisms", "arms")
METHODS = {"kineverse": FULL, "baseline": BASELINE}


def levels_with_outliers(noise: Sequence[tuple[float, float]], outliers: float) -> list[Level]:
    """The noise levels, then the middle one (of the sorted list) with ``outliers``."""
    out = [Level(mm, deg) for mm, deg in sorted(noise)]
    if outliers > 0 and out:
        middle = out[len(out) // 2]
        out.append(Level(middle.mm, middle.deg, outliers))
    return out


def scenes(groups: Sequence[str], steps: int, kitchen: str = "subtrees") -> list[Any]:
    """The scenes of ``groups`` with ``steps`` observations per joint motion; the kitchen
    per articulated sub-tree or (``kitchen="whole"``) as one scene of 24 parts."""
    build: dict[str, Callable[[], list[Any]]] = {
        "kitchen": lambda: (
            [kitchen_whole(steps)] if kitchen == "whole" else kitchen_subtrees(steps)
        ),
        "mechanisms": lambda: mechanisms(steps),
        "arms": lambda: [arm("panda", steps), arm("ur5", steps)],
    }
    return [s for g in groups for s in build[g]()]


def _bar(total: int, progress: bool) -> Any:
    if not progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is the 'progress' extra
        return None
    return tqdm(total=total, desc="estimation", unit="pair")


def evaluate(
    levels: Sequence[Level],
    groups: Sequence[str],
    steps: int,
    seed: int,
    progress: bool,
    kitchen: str = "subtrees",
) -> list[dict[str, Any]]:
    """Every scene of ``groups`` at every level with both methods: one run per (level,
    method) with its scenes' scores."""
    chosen = scenes(groups, steps, kitchen)
    pairs = sum(len(s.poses) * (len(s.poses) - 1) // 2 for s in chosen)
    bar = _bar(pairs * len(levels) * len(METHODS), progress)
    runs = []
    try:
        for k, level in enumerate(levels):
            for method, families in METHODS.items():
                rows = []
                for i, scene in enumerate(chosen):
                    if bar is not None:
                        bar.set_postfix_str(f"{level.label}, {method}, {scene.name}")
                    # the same seed per (level, scene): both methods see the same data
                    rows.append(run_scene(scene, level, families, seed + 1000 * k + i))
                    if bar is not None:
                        bar.update(rows[-1]["pairs"])
                runs.append({"level": vars(level), "label": level.label, "method": method,
                             "scenes": rows})  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    return runs


def main(
    *,
    noise: Sequence[tuple[float, float]] = DEFAULT_LEVELS,
    outliers: float = 0.1,
    groups: Sequence[str] = GROUPS,
    steps: int = 20,
    seed: int = 0,
    out: str | FilePath = "estimation",
    progress: bool = True,
    plots: bool = True,
    kitchen: str = "subtrees",
) -> dict[str, Any]:
    """Run every scene of ``groups`` at every level with both methods; write
    ``estimation.md``, ``summary.json`` and the plots into ``out``; return the summary."""
    levels = levels_with_outliers(noise, outliers)
    runs = evaluate(levels, groups, steps, seed, progress, kitchen)
    outdir = FilePath(out)
    outdir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {
        "steps": steps,
        "seed": seed,
        "groups": list(groups),
        "kitchen": kitchen,
        "families": {m: list(f) for m, f in METHODS.items()},
        "levels": [vars(lv) for lv in levels],
        "aggregate": aggregate(runs),
        "runs": runs,
    }
    summary["table"] = str(write_table(outdir / "estimation.md", summary))
    if plots:
        summary["figures"] = [str(p) for p in plot(outdir, summary)]
    (outdir / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
