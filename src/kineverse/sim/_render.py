"""Offscreen pictures of a simulation: MuJoCo's renderer (EGL, else OSMesa, chosen by
``MUJOCO_GL`` before MuJoCo is imported), a top view drawn from the link poses if no
OpenGL context can be made."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ._physics import Simulation

__all__ = ["FrameRecorder", "Renderer"]


class Renderer:
    """Renders ``sim`` from a free camera looking at ``lookat`` [m] from ``distance`` [m],
    ``azimuth`` and ``elevation`` [deg]; :attr:`backend` says what draws ("mujoco" or
    "model" when no OpenGL context could be made, :attr:`reason` why)."""

    def __init__(
        self,
        sim: Simulation,
        *,
        width: int = 640,
        height: int = 480,
        lookat: Sequence[float] = (0.9, 0.5, 0.5),
        distance: float = 4.0,
        azimuth: float = 75.0,
        elevation: float = -25.0,
    ) -> None:
        import mujoco

        self.sim = sim
        self.width, self.height = width, height
        self._renderer: Any = None
        self._mj = sim.mj
        self.reason = _unusable_backend()
        if not self.reason:
            try:
                self._renderer = mujoco.Renderer(sim.mj, height, width)
            except Exception as exc:  # no EGL/OSMesa: GL errors of several kinds
                self.reason = f"{type(exc).__name__}: {exc}"
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = lookat
        self.camera.distance, self.camera.azimuth = distance, azimuth
        self.camera.elevation = elevation
        self.options = mujoco.MjvOption()
        self.options.geomgroup[:] = [1, 1, 0, 0, 0, 0]  # visuals, not collision shapes

    @property
    def backend(self) -> str:
        return "mujoco" if self._renderer is not None else "model"

    def render(self) -> np.ndarray:
        """An (height, width, 3) uint8 picture of the current state."""
        if self._renderer is None:
            return self._top_view()
        if self.sim.mj is not self._mj:  # the scene was rebuilt: a renderer for the new one
            import mujoco

            self._renderer.close()
            self._mj = self.sim.mj
            self._renderer = mujoco.Renderer(self._mj, self.height, self.width)
        self._renderer.update_scene(self.sim.data, self.camera, self.options)
        return np.asarray(self._renderer.render())

    def _top_view(self) -> np.ndarray:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = plt.figure(figsize=(self.width / 100, self.height / 100), dpi=100)
        ax = fig.add_subplot(111)
        data, mj = self.sim.data, self.sim.mj
        ax.scatter(data.xpos[1:, 0], data.xpos[1:, 1], s=4, c=mj.body_rootid[1:], cmap="tab10")
        ax.set_aspect("equal")
        ax.set_title(f"t = {self.sim.time:.2f} s (top view of the link origins)")
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        picture = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        plt.close(fig)
        return picture

    def save(self, file: str | FilePath) -> FilePath:
        """Write the current picture as a PNG."""
        import matplotlib.image

        file = FilePath(file)
        matplotlib.image.imsave(file, self.render())
        return file

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class FrameRecorder:
    """Renders ``sim`` into ``directory/frame_NNNN.png`` every ``interval`` s of sim time;
    call it after each step (``SimulatorNode.run(on_tick=recorder)``)."""

    def __init__(
        self, sim: Simulation, directory: str | FilePath, *, interval: float = 0.5, **camera: Any
    ) -> None:
        self.directory = FilePath(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.renderer = Renderer(sim, **camera)
        self.interval = interval
        self.files: list[str] = []
        self._next = sim.time

    def __call__(self, node: Any = None) -> None:
        sim = self.renderer.sim
        if sim.time + 1e-9 >= self._next:
            self._next += self.interval
            self.files.append(
                str(self.renderer.save(self.directory / f"frame_{len(self.files):04d}.png"))
            )

    def close(self) -> dict[str, Any]:
        """Stop; returns what was written and how it was drawn."""
        backend = self.renderer.backend
        self.renderer.close()
        return {"directory": str(self.directory), "count": len(self.files),
                "backend": backend, "reason": self.renderer.reason}  # fmt: skip


def _unusable_backend() -> str:
    """Why MuJoCo's renderer cannot be made here ("" if it can): MuJoCo chose GLFW because
    it was imported before ``kineverse.sim`` set ``MUJOCO_GL``, and there is no display
    (making that context aborts the process instead of raising)."""
    import os

    from mujoco import gl_context

    backend = getattr(gl_context.GLContext, "__module__", "")
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if backend.endswith("glfw") and not display:
        return (
            "MuJoCo was imported before kineverse.sim without MUJOCO_GL and there is no "
            "display: set MUJOCO_GL=egl (or import kineverse.sim first)"
        )
    return ""
