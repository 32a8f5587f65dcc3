"""Fig. 4.11 of the thesis: a differential-drive base driven by constant wheel velocities.

The base pose (x, y, θ) of a :class:`~kineverse.kinematics.DiffDriveJoint` carries
augmented gradients with extra entries for the wheel velocities (docs/design.md §4):
∇x = {ẋ: 1, ω_l: r/2 cos θ, ω_r: r/2 cos θ}, ∇y likewise with sin θ,
∇θ = {θ̇: 1, ω_l: −r/L, ω_r: r/L}. The tangent of the pose is compiled once and integrated
(classic Runge–Kutta, 4th order) for each wheel command, from the origin.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint
from ..model import Path

#: Wheel radius r [m] and wheel separation L [m] of the thesis' example.
WHEEL_RADIUS = 0.05
WHEEL_SEPARATION = 0.4
#: The six (ω_l, ω_r) commands of Fig. 4.11 [rad/s].
COMMANDS: tuple[tuple[float, float], ...] = (
    (-0.8, -0.8),
    (-1.0, 0.0),
    (0.0, -1.0),
    (0.8, 0.8),
    (1.0, 0.0),
    (0.0, 1.0),
)


def diff_drive_base(
    name: str = "base", *, radius: float = WHEEL_RADIUS, separation: float = WHEEL_SEPARATION
) -> DiffDriveJoint:
    """A differential-drive joint from ``world`` to ``<name>/link`` (the kinematics layer's)."""
    return DiffDriveJoint(
        f"{name}/joint",
        Path("world"),
        Path(f"{name}/link"),
        wheel_radius=radius,
        wheel_separation=separation,
    )


def simulate(
    commands: Sequence[tuple[float, float]] = COMMANDS,
    *,
    steps: int = 100,
    dt: float = 0.1,
    radius: float = WHEEL_RADIUS,
    separation: float = WHEEL_SEPARATION,
) -> np.ndarray:
    """Integrate the base pose along its tangent for each constant wheel command.

    Returns:
        An array (len(commands), steps + 1, 3) of (x, y, θ), starting at the origin.
    """
    base = diff_drive_base(radius=radius, separation=separation)
    state = base.dofs()
    tangent = km.vstack([km.tangent(e) for e in base.coordinates()])
    args = [*state, *(s.derivative() for s in state), *base.wheels]
    rate = km.compile(tangent, args)
    out = np.zeros((len(commands), steps + 1, 3))
    for i, (wl, wr) in enumerate(commands):
        inputs = np.zeros(len(args))
        inputs[6:] = (wl, wr)  # the base's own velocities stay 0: only the wheels drive

        def f(s: np.ndarray, inputs: np.ndarray = inputs) -> np.ndarray:
            inputs[:3] = s
            return rate(inputs)

        s = np.zeros(3)
        for k in range(steps):
            k1 = f(s)
            k2 = f(s + dt / 2 * k1)
            k3 = f(s + dt / 2 * k2)
            k4 = f(s + dt * k3)
            s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[i, k + 1] = s
    return out


def plot(
    trajectories: np.ndarray,
    commands: Sequence[tuple[float, float]],
    out: FilePath,
    *,
    duration: float,
) -> FilePath:
    """Draw the trajectories (with start and end headings) into a PNG file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.2))
    arrow = 0.04  # [m] length of the end-heading arrows
    for traj, (wl, wr) in zip(trajectories, commands, strict=True):
        (line,) = ax.plot(traj[:, 0], traj[:, 1], label=f"ω_l={wl:+.1f}, ω_r={wr:+.1f} rad/s")
        x, y, th = traj[-1]
        ax.annotate(
            "",
            xy=(x + arrow * np.cos(th), y + arrow * np.sin(th)),
            xytext=(x, y),
            arrowprops={"arrowstyle": "->", "color": line.get_color()},
        )
    ax.plot([0], [0], "ko", label="start (heading +x)")
    ax.plot([], [], "k", marker=r"$\rightarrow$", ls="", ms=12, label="heading at the end")
    xy = trajectories[:, :, :2].reshape(-1, 2)
    pad = 1.5 * arrow  # the arrows stay inside the axes
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"Differential drive, r={WHEEL_RADIUS} m, L={WHEEL_SEPARATION} m, {duration:g} s each"
    )
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(out: str | FilePath = "diffdrive.png", *, steps: int = 100, dt: float = 0.1) -> dict:
    """Simulate the six commands, write the figure and return a summary."""
    if steps < 1 or not dt > 0:
        raise KineverseError(f"need --steps ≥ 1 and --dt > 0, got steps={steps}, dt={dt}")
    trajectories = simulate(COMMANDS, steps=steps, dt=dt)
    path = plot(trajectories, COMMANDS, FilePath(out), duration=steps * dt)
    return {
        "figure": str(path),
        "final_poses": {
            f"{wl:+.1f},{wr:+.1f}": [round(float(v), 6) for v in traj[-1]]
            for (wl, wr), traj in zip(COMMANDS, trajectories, strict=True)
        },
    }
