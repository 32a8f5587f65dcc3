"""The viewer's side panel: display toggles, one slider per free DoF, the model's paths
and a status line."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from .. import math as km
from ..model import Model
from ._scene import BodyNodes

__all__ = ["Panel", "slider_range"]

#: Range of a slider for a DoF without position limits: revolute-like (radians) and other.
UNBOUNDED_ANGLE = (-math.pi, math.pi)
UNBOUNDED = (-2.0, 2.0)
MAX_PATH_LINES = 400


def slider_range(model: Model, symbol: km.Symbol) -> tuple[float, float]:
    """The position limits of ``symbol`` from the model's constraints; ±π for a DoF
    without limits whose name looks angular, ±2 otherwise."""
    lo, hi = model.bounds(symbol)
    if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
        return lo, hi
    name = symbol.dof.rsplit("/", 1)[-1].lower()
    default = (
        UNBOUNDED_ANGLE if any(k in name for k in ("theta", "yaw", "rot", "angle")) else (UNBOUNDED)
    )
    lo = lo if math.isfinite(lo) else min(default[0], hi - 1 if math.isfinite(hi) else 0)
    hi = hi if math.isfinite(hi) else max(default[1], lo + 1)
    return lo, hi


class Panel:
    """GUI elements of a viewer; ``on_slider(symbol, value)`` is called when a user moves
    a slider (not when the program sets it)."""

    def __init__(
        self,
        server: Any,
        nodes: BodyNodes,
        on_slider: Callable[[km.Symbol, float], None],
        *,
        joints: bool = True,
    ) -> None:
        self.server = server
        self.on_slider = on_slider
        self.sliders: dict[km.Symbol, Any] = {}
        self._ranges: dict[km.Symbol, tuple[float, float]] = {}
        gui = server.gui
        self.status = gui.add_markdown("starting…")
        with gui.add_folder("View"):
            self.visuals = gui.add_checkbox("Visual meshes", True)
            self.collisions = gui.add_checkbox("Collision shapes", False)
            self.frames = gui.add_checkbox("Frames", False)
        self.visuals.on_update(lambda _: nodes.set_visibility(visuals=self.visuals.value))
        self.collisions.on_update(lambda _: nodes.set_visibility(collisions=self.collisions.value))
        self.frames.on_update(lambda _: nodes.set_visibility(frames=self.frames.value))
        self.joints = gui.add_folder("Joints", visible=joints)
        self.paths_folder = gui.add_folder("Model paths", expand_by_default=False)
        with self.paths_folder:
            self.paths = gui.add_markdown("")

    def set_dofs(
        self, model: Model, symbols: Iterable[km.Symbol], values: Mapping
    ) -> dict[km.Symbol, float]:
        """One slider per symbol (within its limits); sliders of other symbols go.
        Returns the values of the new sliders (``values`` clamped to the limits)."""
        initial: dict[km.Symbol, float] = {}
        wanted = {s: slider_range(model, s) for s in symbols}
        for s in [s for s in self.sliders if self._ranges.get(s) != wanted.get(s)]:
            self.sliders.pop(s).remove()
        short = [s.dof.rsplit("/", 1)[-1] for s in wanted]
        with self.joints:
            for symbol, (lo, hi) in wanted.items():
                if symbol in self.sliders:
                    continue
                name = symbol.dof.rsplit("/", 1)[-1]
                label = name if short.count(name) == 1 else symbol.dof
                value = initial[symbol] = min(max(float(values.get(symbol, 0.0)), lo), hi)
                slider = self.server.gui.add_slider(
                    label, lo, hi, (hi - lo) / 1000, value, hint=symbol.dof
                )
                slider.on_update(self._moved(symbol, slider))
                self.sliders[symbol] = slider
                self._ranges[symbol] = (lo, hi)
        return initial

    def _moved(self, symbol: km.Symbol, slider: Any) -> Callable[[Any], None]:
        def moved(_event: Any) -> None:
            self.on_slider(symbol, float(slider.value))

        return moved

    def show_values(self, values: Mapping[km.Symbol, float]) -> None:
        """Move the sliders to ``values`` (as a program, not a user, does)."""
        for symbol, value in values.items():
            slider = self.sliders.get(symbol)
            if slider is not None and abs(slider.value - value) > 1e-12:
                slider.value = value

    def set_paths(self, model: Model, depth: int = 3) -> None:
        lines = [f"{'  ' * (len(p) - 1)}{p.name}" for p in model.paths(depth=depth)]
        more = len(lines) - MAX_PATH_LINES
        text = "\n".join(lines[:MAX_PATH_LINES]) + (f"\n… {more} more" if more > 0 else "")
        self.paths.content = f"```\n{text}\n```" if lines else "*empty model*"
