"""The gallery of Table 4.1: one example per capability, each a model plus a picture.

``kineverse demo gallery`` writes a PNG per example (frames drawn as a stick figure,
matplotlib offscreen) and ``table_4_1.md``, the capability table, filled from the checks
each example runs. The platform and the faucet are reconstructions from the thesis'
parameters (eq. 4.2–4.4 and 4.10–4.11, and its original code's offsets), not
transcriptions of the equations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FilePath

from ..errors import KineverseError
from ..model import Model
from ._gallery_decor import DECORATIONS
from ._gallery_draw import render as render
from ._gallery_loops import four_bar as four_bar
from ._gallery_loops import platform as platform
from ._gallery_mechanisms import crank_slider as crank_slider
from ._gallery_mechanisms import faucet as faucet
from ._gallery_mechanisms import locked_door as locked_door
from ._gallery_mechanisms import screw_and_ball as screw_and_ball
from ._gallery_robots import fetch_chain as fetch_chain
from ._gallery_robots import fetch_diffdrive as fetch_diffdrive
from ._gallery_robots import fetch_tree as fetch_tree
from ._gallery_robots import gripper_mimic as gripper_mimic
from ._gallery_robots import pr2 as pr2


@dataclass(frozen=True)
class Example:
    """A gallery entry: the capability it shows, whether URDF / the thesis' system could
    express it, and a builder returning (model, state, check) — check() → bool."""

    name: str
    capability: str
    urdf: bool
    thesis: bool
    build: Callable[[], tuple[Model, dict, Callable[[], bool]]]


EXAMPLES = [
    Example("fetch_chain", "kinematic chain", True, True, fetch_chain),
    Example("fetch_tree", "kinematic tree", True, True, fetch_tree),
    Example("gripper_mimic", "linear dependency (mimic)", True, True, gripper_mimic),
    Example("fetch_diffdrive", "differential drive", False, True, fetch_diffdrive),
    Example("pr2", "large robot (PR2)", True, True, pr2),
    Example("crank_slider", "non-linear coupling (crank-slider)", False, True, crank_slider),
    Example("locked_door", "state-dependent lock (door and handle)", False, True, locked_door),
    Example("screw_ball", "screw and ball joints", False, True, screw_and_ball),
    Example("platform", "two-actuator pitch/roll platform", False, True, platform),
    Example("faucet", "faucet: flow and temperature expressions", False, True, faucet),
    Example("four_bar", "kinematic loop (four-bar)", False, False, four_bar),
]


def main(outdir: str | FilePath = "gallery", *, only: list[str] | None = None) -> dict:
    """Build, check and draw every example; write ``table_4_1.md``."""
    outdir = FilePath(outdir)
    unknown = sorted(set(only or ()) - {ex.name for ex in EXAMPLES})
    if unknown:
        raise KineverseError(
            f"no gallery example {', '.join(map(repr, unknown))}; there are: "
            f"{', '.join(ex.name for ex in EXAMPLES)}"
        )
    rows, results = [], {}
    for ex in EXAMPLES:
        if only and ex.name not in only:
            continue
        model, state, check = ex.build()
        ok = bool(check())
        picture = render(
            model,
            state,
            outdir / f"{ex.name}.png",
            ex.capability,
            decorate=DECORATIONS.get(ex.name),
        )
        results[ex.name] = {"check": ok, "picture": str(picture)}
        mark = {True: "✓", False: "✗"}
        rows.append(
            f"| {ex.capability} | {mark[ex.urdf]} | {mark[ex.thesis]} | {mark[ok]} | `{ex.name}` |"
        )
    table = (
        "| capability | URDF | thesis | Kineverse (checked) | example |\n"
        "|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )
    (outdir / "table_4_1.md").write_text(table)
    return {"examples": results, "table": str(outdir / "table_4_1.md")}
