"""The viser server a viewer draws in: 127.0.0.1, z up, cheap lighting and a ground grid
that software WebGL draws fast."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import KineverseError

__all__ = ["add_grid", "server_url", "start_server"]


def start_server(host: str, port: int, *, shadows: bool = False, environment: bool = False) -> Any:
    """A viser server on ``host:port`` (its own bundled client; nothing from the internet),
    z up, with a ground grid.

    Shadows and the environment map (image-based lighting) cost much in software WebGL:
    the browser builds the map's prefiltered cube maps before it shows anything (8–20 s
    on two CPU cores without a GPU), so both are opt-in; without the map a hemisphere
    light beside viser's two directional lights lights the (non-metallic) meshes."""
    import viser

    try:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as exc:
        raise KineverseError(
            f"cannot serve the viewer on {host}:{port}: {exc}; pass another "
            "--port (0 picks a free one)"
        ) from exc
    server.scene.set_up_direction("+z")
    server.scene.configure_default_lights(cast_shadow=shadows)
    if not environment:
        server.scene.configure_environment_map(None)
        server.scene.add_light_hemisphere(
            "/kineverse_sky",
            sky_color=(255, 255, 255),
            ground_color=(110, 110, 120),
            intensity=1.5,
            position=(0.0, 0.0, 1.0),  # three.js lights the sky side from its position
        )
    add_grid(server.scene)
    return server


def add_grid(scene: Any, size: float = 20.0, cell: float = 0.5, section: float = 1.0) -> Any:
    """A ground grid of thin flat strips (cells light, sections darker), two draw calls.

    viser's own grid is a plane whose shader draws the lines per pixel: software WebGL
    spends about as long on it as on the whole PR2 and kitchen (25-40 ms a frame)."""
    ticks = np.arange(-size / 2, size / 2 + cell / 2, cell)
    major = np.isclose(np.remainder(ticks + section / 4, section), section / 4, atol=1e-6)
    handles = []
    for name, chosen, width, grey in (
        ("cells", ~major, 0.008, 228),
        ("sections", major, 0.014, 205),
    ):
        vertices, faces = _strips(ticks[chosen], size / 2, width)
        handles.append(
            scene.add_mesh_simple(
                f"/grid/{name}",
                vertices,
                faces,
                color=(grey, grey, grey),
                side="double",
                cast_shadow=False,
                receive_shadow=False,
            )
        )
    return handles


def _strips(at: np.ndarray, half: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Rectangles on the ground along y at x = ``at`` and along x at y = ``at``."""
    n = len(at)
    lo, hi = at - width / 2, at + width / 2
    ys = np.stack([lo, hi, hi, lo], axis=1)
    xs = np.tile([-half, -half, half, half], (n, 1))
    along_x = np.stack([xs, ys, np.zeros_like(xs)], axis=2).reshape(-1, 3)
    along_y = along_x[:, [1, 0, 2]]
    vertices = np.concatenate([along_x, along_y]).astype(np.float32)
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    faces = (np.arange(2 * n)[:, None, None] * 4 + quad).reshape(-1, 3).astype(np.uint32)
    return vertices, faces


def server_url(server: Any) -> str:
    """The address to open in a browser (127.0.0.1 when serving on every interface)."""
    host = server.get_host()
    return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{server.get_port()}"
